# reflectance on Kubernetes: a Deployment and a ClusterIP Service.
#
# The service is stateless (no sessions, no disk, no cache shared between requests), so it
# scales out by adding replicas behind the Service; each pod sheds load beyond
# REFLECTANCE_MAX_CONCURRENT with 503 + Retry-After instead of queueing.
# On rollout the pod gets SIGTERM: /readyz turns 503 at once, the listener stays open for
# REFLECTANCE_DRAIN_DELAY_MS so that the endpoints controller removes the pod, then the
# requests in flight get REFLECTANCE_SHUTDOWN_GRACE_MS to finish and the process exits 0
# (inside the grace period in every case: what is still running then is cancelled).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: reflectance
  labels:
    app.kubernetes.io/name: reflectance
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: reflectance
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: reflectance
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
      containers:
        - name: reflectance
          image: reflectance:0.1.0
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
          env:
            - name: REFLECTANCE_ADDR
              value: "0.0.0.0:8080"
            - name: REFLECTANCE_LOG_FORMAT
              value: json
            - name: REFLECTANCE_MAX_BODY_BYTES
              value: "8388608"
            - name: REFLECTANCE_MAX_EVALUATIONS
              value: "2000000"
            - name: REFLECTANCE_DEADLINE_MS
              value: "30000"
            # Twice the CPU limit: beyond that, requests are shed with 503.
            - name: REFLECTANCE_MAX_CONCURRENT
              value: "4"
            - name: REFLECTANCE_DRAIN_DELAY_MS
              value: "5000"
            # Drain delay + grace stay below terminationGracePeriodSeconds (45 s): after it,
            # work still running is cancelled and the process exits 0 by itself.
            - name: REFLECTANCE_SHUTDOWN_GRACE_MS
              value: "30000"
            # The answers in flight hold at most this much; with the process's own ~50 MB the
            # pod stays under its memory limit below. Answers over REFLECTANCE_STREAM_BYTES are
            # streamed and hold only their pieces in flight (~12 MB each) of it, so no answer
            # size and no client that never reads can take the pod past the limit.
            - name: REFLECTANCE_MEMORY_BUDGET_BYTES
              value: "671088640"
            # /v1/evaluate answers larger than this (JSON, .npy, raw) are streamed in pieces.
            - name: REFLECTANCE_STREAM_BYTES
              value: "33554432"
            # Repeated /v1/lut and /v1/albedo answers are kept in this many bytes per pod.
            - name: REFLECTANCE_CACHE_BYTES
              value: "67108864"
            # Table buffers kept for reuse after their answers are sent.
            - name: REFLECTANCE_BUFFER_POOL_BYTES
              value: "67108864"
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "2"
              # REFLECTANCE_MEMORY_BUDGET_BYTES (640 MiB) + REFLECTANCE_CACHE_BYTES (64 MiB)
              # + REFLECTANCE_BUFFER_POOL_BYTES (64 MiB) + the process (~50 MB) + headroom.
              memory: 1Gi
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
---
apiVersion: v1
kind: Service
metadata:
  name: reflectance
  labels:
    app.kubernetes.io/name: reflectance
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: reflectance
  ports:
    - name: http
      port: 80
      targetPort: http
