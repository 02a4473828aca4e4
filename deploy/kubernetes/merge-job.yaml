# The merge of deploy/kubernetes/render-job.yaml's shards (docs/cluster.md): apply it once the
# render Job has completed.
apiVersion: batch/v1
kind: Job
metadata:
  name: neelab-merge
  labels:
    app: neelab
spec:
  completions: 1
  backoffLimit: 2
  template:
    metadata:
      labels:
        app: neelab
    spec:
      restartPolicy: OnFailure
      containers:
        - name: merge
          image: neelab:cpu
          command: ["/bin/sh", "-c", "neelab merge /out/shard-*.exr -o /out/merged.exr"]
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: neelab-out
