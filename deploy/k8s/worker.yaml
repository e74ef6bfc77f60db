# GPU workers (--role worker): one NVIDIA GPU per pod, baking jobs from the shared queue. They
# serve /livez, /readyz and /metrics only, so no Service points at them. KEDA (keda.yaml) sets
# the replica count from the queue depth; `replicas` below is only the start.
# The image is a PLACEHOLDER: push deploy/docker/Dockerfile's nvidia target there. Needs the
# NVIDIA device plugin (or GPU operator), which provides the nvidia.com/gpu resource and the
# driver libraries (libnvidia-opencl.so.1) in the container.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: hbake-worker
  namespace: hbake
  labels:
    app.kubernetes.io/name: hbake
    app.kubernetes.io/component: worker
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: hbake
      app.kubernetes.io/component: worker
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 1
      maxSurge: 0   # a surge pod would wait for a free GPU
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hbake
        app.kubernetes.io/component: worker
    spec:
      # SIGTERM (scale-down, rollout, node drain) drains: the running job has --drain-seconds
      # (60) to finish, then goes back to the queue for another worker (that attempt does not
      # count as lost). The grace period must stay above it: 90 > 60.
      terminationGracePeriodSeconds: 90
      automountServiceAccountToken: false
      # Where the cluster needs it for GPU containers: runtimeClassName: nvidia
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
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
          image: registry.example.com/hbake:nvidia
          args:
            - --role=worker
            - --store=$(HBAKE_STORE)
            # Not loopback: the kubelet probes the pod IP. A non-loopback listen needs token
            # auth (/livez and /readyz stay open; /metrics needs a read token).
            - --listen=0.0.0.0:8080
            - --data-dir=/var/lib/hbake
            - --auth=token
            - --devices=all
            - --port-file=/run/hbake/hbaked.port
            - --drain-seconds=60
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
            - name: NVIDIA_DRIVER_CAPABILITIES
              value: compute,utility
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          # The first start compiles the kernels for the GPU (cached in /var/cache/hbake for
          # the pod's life): up to 5 minutes before the first readiness check counts.
          startupProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 60
          # Ready: devices up, kernels built, not draining, store answering. Counts for the
          # rollout and for the PodDisruptionBudget (no traffic is routed by it).
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          livenessProbe:
            httpGet:
              path: /livez
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 16Gi
              nvidia.com/gpu: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/hbake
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
        - name: run
          emptyDir:
            medium: Memory
            sizeLimit: 1Mi
        # Kernel binaries (hbaked's, NVIDIA's); must allow exec for PoCL images too.
        - name: cache
          emptyDir:
            sizeLimit: 2Gi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
