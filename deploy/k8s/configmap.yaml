# Settings every hbaked of the farm shares. The store URL carries no password (PGPASSWORD
# comes from the hbake-db Secret); any libpq parameter may follow, e.g.
# ?sslmode=verify-full&sslrootcert=/etc/hbake/db-ca.crt&connect_timeout=5.
apiVersion: v1
kind: ConfigMap
metadata:
  name: hbake
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
data:
  store-url: postgresql://hbake@postgres.hbake.svc.cluster.local:5432/hbake?connect_timeout=5
