# Worker autoscaling on queue depth with KEDA (keda.sh, v2; install KEDA first). KEDA's
# operator queries the farm's database itself, with the Secret's url (fully qualified host:
# it runs in its own namespace; a NetworkPolicy in front of PostgreSQL must admit it).
apiVersion: keda.sh/v1alpha1
kind: TriggerAuthentication
metadata:
  name: hbake-db
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
spec:
  secretTargetRef:
    - parameter: connection
      name: hbake-db
      key: url
---
# Desired workers = ceil((queued + running jobs) / targetQueryValue), between min and max.
# A worker pod has one GPU and bakes one job at a time, so targetQueryValue "1" asks for one
# pod per job waiting or running. minReplicaCount 0: with an empty queue the GPUs are given
# back; the API still accepts jobs with no worker up (they wait in the queue), and the first
# one starts a worker (pod start + kernel build before it runs). A scale-down SIGTERMs a pod
# that may be busy: its job is re-queued after --drain-seconds (cooldownPeriod and the HPA's
# scale-down window below keep that rare).
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: hbake-worker
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: worker
spec:
  scaleTargetRef:
    name: hbake-worker
  minReplicaCount: 0
  maxReplicaCount: 8
  pollingInterval: 15
  cooldownPeriod: 300
  advanced:
    horizontalPodAutoscalerConfig:
      behavior:
        scaleDown:
          stabilizationWindowSeconds: 300
          policies:
            - type: Pods
              value: 1
              periodSeconds: 60
  triggers:
    - type: postgresql
      metadata:
        query: "SELECT COUNT(*) FROM jobs WHERE state IN ('queued','running')"
        targetQueryValue: "1"
        activationTargetQueryValue: "0"
      authenticationRef:
        name: hbake-db
