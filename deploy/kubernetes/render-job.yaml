# A neelab render as a Kubernetes Indexed Job (docs/cluster.md): pod K renders shard K/N of the
# samples into the shared volume; deploy/kubernetes/merge-job.yaml merges them once this Job has
# completed (kubectl wait --for=condition=complete job/neelab-render).
#
# N is `completions` here and N_SHARDS in the environment: keep them equal
# (tests/cluster.rs checks the two agree, and runs the container's command line with
# JOB_COMPLETION_INDEX set).
apiVersion: batch/v1
kind: Job
metadata:
  name: neelab-render
  labels:
    app: neelab
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    metadata:
      labels:
        app: neelab
    spec:
      restartPolicy: OnFailure
      containers:
        - name: render
          # deploy/container/Dockerfile.cpu (lavapipe) or Dockerfile.gpu (NVIDIA).
          image: neelab:cpu
          command: ["/usr/local/bin/neelab-shard"]
          env:
            - name: N_SHARDS
              value: "4"
            - name: SCENE
              value: /scenes/scene.toml
            - name: SPP
              value: "4096"
            - name: OUT_DIR
              value: /out
            - name: EXTRA_FLAGS
              value: "--error-estimate"
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
          volumeMounts:
            - name: scenes
              mountPath: /scenes
              readOnly: true
            - name: out
              mountPath: /out
      volumes:
        - name: scenes
          persistentVolumeClaim:
            claimName: neelab-scenes
        - name: out
          persistentVolumeClaim:
            claimName: neelab-out
