# The API daemons (--role api): take submissions and answer for every job and device of the
# farm; no device. Stateless besides the shared store and data dir, so any number of replicas.
# TLS: a kubernetes.io/tls Secret "hbake-tls" you create (cert-manager, or
#   kubectl -n hbake create secret tls hbake-tls --cert=cert.pem --key=key.pem).
# Tokens (kept in the database, table tokens; every daemon of the farm sees them):
#   kubectl -n hbake exec deploy/hbake-api -- \
#     sh -c 'hbaked token create --store "$HBAKE_STORE" --name farm --scope submit'
# The image is a PLACEHOLDER: push deploy/docker/Dockerfile's pocl (or base) target there.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: hbake-api
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: api
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: hbake
      app.kubernetes.io/component: api
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hbake
        app.kubernetes.io/component: api
    spec:
      # SIGTERM drains: /readyz turns 503 (the Service stops sending), new jobs get 503 with
      # Retry-After, streams end; --drain-seconds 10 < 30.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: hbaked
          image: registry.example.com/hbake:pocl
          args:
            - --role=api
            - --store=$(HBAKE_STORE)
            - --listen=0.0.0.0:8443
            - --data-dir=/var/lib/hbake
            - --auth=token
            - --tls-cert=/etc/hbake/tls/tls.crt
            - --tls-key=/etc/hbake/tls/tls.key
            - --port-file=/run/hbake/hbaked.port
            - --drain-seconds=10
          env:
            - name: HBAKE_STORE
              valueFrom:
                configMapKeyRef:
                  name: hbake
                  key: store-url
            - name: PGPASSWORD
              valueFrom:
                secretKeyRef:
                  name: hbake-db
                  key: password
            - name: HBAKE_HEALTH_URL
              value: https://127.0.0.1:8443/livez
          ports:
            - name: https
              containerPort: 8443
              protocol: TCP
          # /readyz: 200 when not draining and the store answers; 503 with the reason otherwise.
          readinessProbe:
            httpGet:
              path: /readyz
              port: https
              scheme: HTTPS
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          # /livez: 200 while the process runs.
          livenessProbe:
            httpGet:
              path: /livez
              port: https
              scheme: HTTPS
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              # Bodies being received at once: --max-uploads-in-flight-mb (1024).
              memory: 3Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/hbake
            - name: tls
              mountPath: /etc/hbake/tls
              readOnly: true
            - name: run
              mountPath: /run/hbake
            - name: cache
              mountPath: /var/cache/hbake
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: hbake-data
        - name: tls
          secret:
            secretName: hbake-tls
            defaultMode: 0440
        - name: run
          emptyDir:
            medium: Memory
            sizeLimit: 1Mi
        - name: cache
          emptyDir:
            sizeLimit: 1Gi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
---
apiVersion: v1
kind: Service
metadata:
  name: hbake-api
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: api
spec:
  # ClusterIP: put a LoadBalancer, or an Ingress/Gateway with TLS passthrough, in front to
  # reach it from the studio network.
  type: ClusterIP
  selector:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: api
  ports:
    - name: https
      port: 8443
      targetPort: https
      protocol: TCP
