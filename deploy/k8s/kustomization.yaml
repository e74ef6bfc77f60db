# kubectl apply -k deploy/k8s   (after replacing the placeholders: secret.yaml, the images,
# the PVC's storageClassName; and creating the hbake-tls Secret). keda.yaml needs KEDA's CRDs.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - namespace.yaml
  - secret.yaml
  - configmap.yaml
  - pvc.yaml
  - api.yaml
  - worker.yaml
  - pdb.yaml
  - networkpolicy.yaml
  - keda.yaml
