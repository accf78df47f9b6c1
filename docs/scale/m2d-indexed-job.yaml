# kubectl apply -f m2d-indexed-job.yaml: 8 pods, pod i runs shard i of the manifest.
# A retried pod (node loss, eviction) resumes: finished songs are kept, half-written ones redone.
apiVersion: batch/v1
kind: Job
metadata:
  name: m2d-catalogue
spec:
  completionMode: Indexed     # sets JOB_COMPLETION_INDEX = 0..completions-1 in each pod
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3     # Kubernetes >= 1.29; on older clusters use backoffLimit
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: m2d
          image: registry.example.com/m2d:0.2.0
          command: ["m2d-infer"]
          args: ["--model", "/models/paper.m2dw", "--library", "/models/library",
                 "--manifest", "/data/songs.txt", "--shard", "env/8", "--resume",
                 "--out-dir", "/data/out", "--threads", "4"]
          env:
            - {name: OMP_WAIT_POLICY, value: passive}
          resources:
            requests: {cpu: "4", memory: 1Gi}
            limits: {memory: 2Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: models, mountPath: /models, readOnly: true}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: m2d-data}       # ReadWriteMany: every pod writes /data/out
        - name: models
          persistentVolumeClaim: {claimName: m2d-models}
