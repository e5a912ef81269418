# kubectl apply -k deploy/k8s   (after creating the three Secrets; README.md)
resources:
  - namespace.yaml
  - server.yaml
  - workers.yaml
