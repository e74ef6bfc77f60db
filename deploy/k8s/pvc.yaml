# The data dir every daemon shares (uploaded inputs, baked outputs; the queue and the tokens
# are in PostgreSQL): ReadWriteMany, so the API pods and every worker mount it at once.
# storageClassName is a PLACEHOLDER: name an RWX class of your cluster (NFS, CephFS, a cloud
# file share). It must give close-to-open consistency and atomic rename within a directory
# (docs/deploy.md, "A farm"). Where the class ignores fsGroup (many NFS provisioners), the
# export must be writable by uid 10001.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: hbake-data
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
spec:
  accessModes: ["ReadWriteMany"]
  storageClassName: nfs-rwx
  resources:
    requests:
      storage: 500Gi
