apiVersion: v1
kind: Namespace
metadata:
  name: hbake
  labels:
    app.kubernetes.io/name: hbake
