# Image for deploy/k8s (server and workers): docker build -f deploy/k8s/Dockerfile -t granlab:latest .
# Not built in this project's CI (no container runtime there); the manifests are validated offline.
FROM debian:12 AS build
WORKDIR /src
COPY . .
RUN ./deploy/setup.sh build \
 && mkdir -p /out/usr/local/bin \
 && cp build/bin/granlab-server build/bin/granlab-worker build/bin/granlab /out/usr/local/bin/ \
 && ldd build/bin/granlab-server build/bin/granlab-worker build/bin/granlab \
      | awk '/=> \//{print $3}' | sort -u | xargs -I{} cp --parents -L {} /out/

FROM debian:12-slim
COPY --from=build /out/ /
RUN useradd --uid 10001 --user-group --no-create-home --shell /usr/sbin/nologin granlab
USER 10001:10001
ENTRYPOINT ["granlab-server"]
