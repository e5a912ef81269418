# granlab-server: one replica (SQLite has one writer) with its database on a
# persistent volume, TLS from the Secret granlab-tls, no local worker pool.
apiVersion: v1
kind: Service
metadata:
  name: granlab-server
  namespace: granlab
  labels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: server}
spec:
  selector: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: server}
  ports:
    - name: grpc
      port: 50551
      targetPort: grpc
      protocol: TCP
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: granlab-server
  namespace: granlab
  labels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: server}
spec:
  serviceName: granlab-server
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: server}
  template:
    metadata:
      labels: {app.kubernetes.io/name: granlab, app.kubernetes.io/component: server}
    spec:
      # SIGTERM: the server stops serving; every acknowledged row is already committed.
      terminationGracePeriodSeconds: 60
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: server
          image: granlab:latest          # built from deploy/k8s/Dockerfile
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --listen=0.0.0.0:50551     # non-loopback: the server requires TLS and tokens
            - --db=/data/granlab.db
            - --workers=0                # workers are the granlab-worker Deployment
            - --tls-cert=/tls/tls.crt
            - --tls-key=/tls/tls.key
          ports:
            - {name: grpc, containerPort: 50551, protocol: TCP}
          readinessProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 20
            failureThreshold: 6
          resources:
            requests: {cpu: 500m, memory: 256Mi}
            limits: {cpu: "2", memory: 2Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: tls, mountPath: /tls, readOnly: true}
            - {name: tmp, mountPath: /tmp}   # SQLite's temporary files; the root filesystem is read-only
      volumes:
        - name: tmp
          emptyDir: {sizeLimit: 1Gi}
        - name: tls
          secret:
            secretName: granlab-tls      # kubectl create secret tls granlab-tls --cert=server.pem --key=server.key
            defaultMode: 288   # = 0440, group-readable: fsGroup 10001 owns it (decimal: YAML 1.1 and 1.2 read 0440 differently)
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 20Gi}
