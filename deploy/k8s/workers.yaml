# granlab workers: replicas = the number of workers (one core each). They pull
# jobs from granlab-server over gRPC with TLS and a worker token from the
# Secret granlab-worker-token (key `token`), read from a file, never from the
# command line. Scale with `kubectl -n granlab scale deploy/granlab-worker --replicas=64`.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: granlab-worker
  namespace: granlab
  labels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: worker}
spec:
  replicas: 4
  selector:
    matchLabels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: worker}
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 25%, maxSurge: 0}
  template:
    metadata:
      labels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: worker}
    spec:
      # SIGTERM: the worker finishes the state it is relaxing (minutes at full
      # size near zero stress), uploads a checkpoint and exits 0. A SIGKILL
      # after the grace period only loses the work since the last checkpoint.
      terminationGracePeriodSeconds: 600
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: worker
          image: granlab:latest
          imagePullPolicy: IfNotPresent
          command: [granlab-worker]
          args: [serve, --ca-cert=/tls/ca.crt, --quiet]
          env:
            - {name: GRANLAB_SERVER, value: "granlab-server.granlab.svc:50551"}
            - {name: GRANLAB_TOKEN_FILE, value: /secrets/token}
          resources:
            requests: {cpu: "1", memory: 256Mi}
            limits: {cpu: "1", memory: 1Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: token, mountPath: /secrets, readOnly: true}
            - {name: ca, mountPath: /tls, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tmp
          emptyDir: {sizeLimit: 64Mi}
        - name: token
          secret:
            secretName: granlab-worker-token   # kubectl create secret generic granlab-worker-token --from-file=token=worker.token
            defaultMode: 288   # = 0440, group-readable: fsGroup 10001 owns it (decimal: YAML 1.1 and 1.2 read 0440 differently)
        - name: ca
          secret:
            secretName: granlab-ca             # kubectl create secret generic granlab-ca --from-file=ca.crt=ca.pem
            items: [{key: ca.crt, path: ca.crt}]
