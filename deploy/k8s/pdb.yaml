# Voluntary disruptions (node drains, cluster upgrades) take at most one worker at a time; each
# evicted worker drains (its job finishes within --drain-seconds or goes back to the queue).
# A PDB does not limit KEDA/HPA scale-downs or rollouts. maxUnavailable (not minAvailable)
# keeps working when KEDA scales the workers to zero.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: hbake-worker
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: worker
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: hbake
      app.kubernetes.io/component: worker
