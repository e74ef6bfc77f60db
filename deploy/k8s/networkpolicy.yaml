# Network policies for the hbake pods (they take effect only with a CNI that enforces them).
# Kubelet probes need no rule: traffic from the node a pod runs on is always allowed. The
# shared volume needs none either: the node mounts it, not the pod.
# PostgreSQL is matched as pods labelled app.kubernetes.io/name=postgresql in any namespace;
# for a database outside the cluster, replace that peer with an ipBlock (cidr: <db>/32).
# DNS is kube-system's kube-dns/CoreDNS pods (label k8s-app=kube-dns); adjust if yours differ.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: hbake-api
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: api
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: hbake
      app.kubernetes.io/component: api
  policyTypes: ["Ingress", "Egress"]
  ingress:
    # The API port, from anywhere (token auth and TLS guard it); narrow with from: if wanted.
    - ports:
        - port: 8443
          protocol: TCP
  egress:
    - to:
        - namespaceSelector: {}
          podSelector:
            matchLabels:
              app.kubernetes.io/name: postgresql
      ports:
        - port: 5432
          protocol: TCP
    - to:
        - namespaceSelector:
            matchLabels:
              kubernetes.io/metadata.name: kube-system
          podSelector:
            matchLabels:
              k8s-app: kube-dns
      ports:
        - port: 53
          protocol: UDP
        - port: 53
          protocol: TCP
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: hbake-worker
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: worker
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: hbake
      app.kubernetes.io/component: worker
  policyTypes: ["Ingress", "Egress"]
  ingress:
    # /metrics for Prometheus in the namespace "monitoring" (needs a read token); the
    # kubelet's probes come from the node and are allowed without a rule.
    - from:
        - namespaceSelector:
            matchLabels:
              kubernetes.io/metadata.name: monitoring
      ports:
        - port: 8080
          protocol: TCP
  # Workers talk to PostgreSQL and DNS only.
  egress:
    - to:
        - namespaceSelector: {}
          podSelector:
            matchLabels:
              app.kubernetes.io/name: postgresql
      ports:
        - port: 5432
          protocol: TCP
    - to:
        - namespaceSelector:
            matchLabels:
              kubernetes.io/metadata.name: kube-system
          podSelector:
            matchLabels:
              k8s-app: kube-dns
      ports:
        - port: 53
          protocol: UDP
        - port: 53
          protocol: TCP
