# The PostgreSQL credentials. PLACEHOLDER VALUES: replace both CHANGE-ME before applying (or
# create the Secret yourself and drop this file):
#   kubectl -n hbake create secret generic hbake-db --from-literal=password=... \
#     --from-literal=url='postgresql://hbake:...@postgres.hbake.svc.cluster.local:5432/hbake'
# password: libpq's PGPASSWORD for hbaked (the --store URL in the ConfigMap has none, so the
#           password is never on a command line).
# url:      the same database with the same password, for KEDA's postgresql scaler
#           (TriggerAuthentication "connection", keda.yaml). KEDA connects from its own
#           namespace: use the fully qualified host name.
apiVersion: v1
kind: Secret
metadata:
  name: hbake-db
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
type: Opaque
stringData:
  password: CHANGE-ME-placeholder-password
  url: postgresql://hbake:CHANGE-ME-placeholder-password@postgres.hbake.svc.cluster.local:5432/hbake
