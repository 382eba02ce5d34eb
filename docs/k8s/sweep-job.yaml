# A celltwin sweep as a Kubernetes Indexed Job: 4 pods, each running one shard of the same grid.
# The control plane sets JOB_COMPLETION_INDEX (0..completions-1) in every pod; CELLTWIN_SHARD_COUNT
# must equal `completions`. Each shard writes its own directory on a shared volume; a pod that is
# retried gets the same index and `--resume` continues what the failed one had flushed.
# After the Job completes, run the merge Job below (or `celltwin merge` anywhere the volume is).
apiVersion: batch/v1
kind: Job
metadata:
  name: celltwin-sweep
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: registry.example/celltwin:latest   # an image with the celltwin binary and its scenarios/assets
          resources:
            requests: { cpu: "2", memory: 2Gi }
            limits: { memory: 4Gi }
          env:
            - name: CELLTWIN_SHARD_COUNT
              value: "4"
          command: ["sh", "-c"]
          args:
            - >-
              exec celltwin sweep scenarios/default.toml
              --seeds 10 --set placement.angle_deg=2,5,10
              --jobs 2 --shard-from-env --resume
              --out /results/shard-$JOB_COMPLETION_INDEX
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: celltwin-results }   # ReadWriteMany
---
# Merge the shards, gate on acceptance (exit 1 fails the Job) and write the HTML report.
# Start it once `kubectl wait --for=condition=complete job/celltwin-sweep` returns.
apiVersion: batch/v1
kind: Job
metadata:
  name: celltwin-sweep-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example/celltwin:latest
          command: ["sh", "-c"]
          args:
            - >-
              celltwin merge /results/shard-0 /results/shard-1 /results/shard-2 /results/shard-3
              --out /results/merged --junit /results/junit.xml;
              code=$?; celltwin report /results/merged; exit $code
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: celltwin-results }
