# kubectl apply -f m2d-server-deployment.yaml: m2d-server behind a Service, 2 replicas.
# Probes: liveness /v1/health, readiness /v1/ready (503 while the model loads and while draining),
# a startup probe that gives a large model time to load. On delete or rollout Kubernetes sends
# SIGTERM: the server stops accepting, finishes in-flight songs for up to --drain-seconds (25),
# exits 0; terminationGracePeriodSeconds (40) leaves room before SIGKILL.
# Resources: the soak benchmark (docs/benchmarks.md#server) measured the resident size of the
# demo model with 2 workers under a mixed load; a larger model adds its weights (mapped, shared
# by the workers) and its workspace per worker. Uploads held at once are bounded by
# (workers + queue) x --max-body-mb.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: m2d-server
  labels: {app: m2d-server}
spec:
  replicas: 2
  selector:
    matchLabels: {app: m2d-server}
  template:
    metadata:
      labels: {app: m2d-server}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      terminationGracePeriodSeconds: 40     # > --drain-seconds
      containers:
        - name: m2d-server
          image: registry.example.com/m2d:0.2.0
          command: ["m2d-server"]
          args: ["--model", "/models/paper.m2dw", "--library", "/models/library",
                 "--host", "0.0.0.0", "--port", "8080", "--token-file", "/secrets/m2d/tokens",
                 "--workers", "2", "--threads", "2", "--queue", "8", "--max-body-mb", "64",
                 "--drain-seconds", "25"]
          env:
            - {name: OMP_WAIT_POLICY, value: passive}
          ports:
            - {name: http, containerPort: 8080}
          startupProbe:
            httpGet: {path: /v1/ready, port: http}
            periodSeconds: 2
            failureThreshold: 60            # up to 2 minutes to load a model
          readinessProbe:
            httpGet: {path: /v1/ready, port: http}
            periodSeconds: 5
            failureThreshold: 1             # out of the Service as soon as a drain starts
          livenessProbe:
            httpGet: {path: /v1/health, port: http}
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            # 4 cores: --workers 2 x --threads 2. Memory: with the demo model the soak measured
            # 29 MB at rest and an 87 MB peak (two 133 s songs analysed at once); the paper fp16
            # model 117 MB after start and 360 MB with two 3-minute songs in flight. The request
            # covers that, the limit adds (2 + 8) x 64 MB of uploads held at once (worst case).
            requests: {cpu: "4", memory: 512Mi}
            limits: {memory: 1536Mi}
          volumeMounts:
            - {name: models, mountPath: /models, readOnly: true}
            - {name: tokens, mountPath: /secrets/m2d, readOnly: true}
      volumes:
        - name: models
          persistentVolumeClaim: {claimName: m2d-models}
        - name: tokens
          secret: {secretName: m2d-tokens}   # kubectl create secret generic m2d-tokens --from-file=tokens
---
apiVersion: v1
kind: Service
metadata:
  name: m2d-server
spec:
  selector: {app: m2d-server}
  ports:
    - {name: http, port: 80, targetPort: http}
