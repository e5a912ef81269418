apiVersion: v1
kind: Namespace
metadata:
  name: granlab
  labels:
    app.kubernetes.io/name: granlab
    pod-security.kubernetes.io/enforce: restricted
