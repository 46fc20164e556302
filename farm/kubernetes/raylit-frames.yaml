# Kubernetes Indexed Job: render frames 0..239 of assets/Fox/Fox.gltf's "Run" animation as 8 pods,
# each the shard of the frame list its completion index names.
#
#   kubectl apply -f farm/kubernetes/raylit-frames.yaml     # the volume claim and the job
#   (copy the scene into the volume: /data/scenes/Fox/ with Fox.gltf, Fox.bin, Texture.png)
#   kubectl wait --for=condition=complete job/raylit-frames --timeout=24h
#
# Kubernetes sets JOB_COMPLETION_INDEX (0..completions-1) in each pod of an Indexed Job, and
# `raylit render --shard auto/N` reads it: pod I renders the I-th of N contiguous, nearly equal chunks
# of the frame list. N in `--shard auto/N` and `completions` must be the same number. Frame N is
# byte-identical whichever pod renders it, so the split does not change the images.
#
# Exit status of the container (docs/cli.md): 0 every frame of the shard is on disk; 1 a frame failed
# (the others are rendered); 2 usage error; 143 stopped by SIGTERM after finishing the frame in flight.
# A retried index starts again with --skip-existing: only the frames not on disk yet are rendered.
# Needs Kubernetes 1.29 or later (backoffLimitPerIndex, podFailurePolicy with FailIndex).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: raylit-data
spec:
  # Every pod reads the scene from and writes its frames to this one volume, from any node.
  accessModes: [ReadWriteMany]
  # storageClassName: a class of the cluster's that provides ReadWriteMany (NFS, CephFS, EFS, ...).
  resources:
    requests:
      storage: 20Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: raylit-frames
  labels:
    app.kubernetes.io/name: raylit
spec:
  completionMode: Indexed
  completions: 8 # = N in --shard auto/N below
  parallelism: 4 # pods running at once
  # A failing index is retried on its own, twice, without using up the other indexes' retries.
  backoffLimitPerIndex: 2
  podFailurePolicy:
    rules:
      # A usage error (a wrong flag, a scene path that does not parse) is the same in every pod.
      - action: FailJob
        onExitCodes:
          containerName: raylit
          operator: In
          values: [2]
      # Evicted, preempted or drained away (raylit exited 143 on the SIGTERM): not the index's fault,
      # so the retry is not counted.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
  template:
    metadata:
      labels:
        app.kubernetes.io/name: raylit
    spec:
      restartPolicy: Never # required by podFailurePolicy; a retry is a new pod
      # On deletion or eviction the container gets SIGTERM, and SIGKILL this many seconds later.
      # raylit finishes the frame in flight, writes it and exits with 143: make this longer than one
      # frame takes, or a frame being written is lost (its temporary .NAME.PID.tmp file may remain).
      terminationGracePeriodSeconds: 300
      containers:
        - name: raylit
          # An image with raylit on the PATH, built from this repository (`cargo install --path .`).
          image: raylit:latest
          # raylit is the container's process 1: the SIGTERM goes to it, not to a shell.
          command:
            - raylit
            - render
            - /data/scenes/Fox/Fox.gltf
            - --animation
            - Run
            - --fps
            - "24"
            - --frames
            - 0..239
            - --shard
            - auto/8
            - --skip-existing
            - --width
            - "1280"
            - --height
            - "720"
            - -o
            - /data/out/fox_####.png
          resources:
            # raylit starts one worker thread per CPU the container may use (its CPU limit).
            requests:
              cpu: "4"
              memory: 2Gi
            limits:
              cpu: "4"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: raylit-data
