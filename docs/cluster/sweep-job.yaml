# A dreamr sweep on Kubernetes: a Job that solves the policies and builds the network once, an
# Indexed Job whose pods are the sweep's shards, and a Job that merges and reports. All three
# share one ReadWriteMany volume (the sweep directory, the policy and network caches, and the
# OpenStreetMap data under osm/). The image is built from docs/cluster/Containerfile.
#
#   kubectl apply -f docs/cluster/sweep-job.yaml -l step=volume
#   kubectl apply -f docs/cluster/sweep-job.yaml -l step=prepare
#   kubectl wait --for=condition=complete job/dreamr-sweep-prepare --timeout=2h
#   kubectl apply -f docs/cluster/sweep-job.yaml -l step=shards
#   kubectl wait --for=condition=complete job/dreamr-sweep --timeout=48h
#   kubectl apply -f docs/cluster/sweep-job.yaml -l step=report
#
# Kubernetes gives each pod of an Indexed Job its index as JOB_COMPLETION_INDEX but not the
# count: DREAMR_SHARD_COUNT must equal `completions`. Every pod must run the same sweep options
# (a shard with others is refused, naming what differs). A pod that is evicted or killed keeps
# the episodes it finished on the volume; its retry resumes from them.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dreamr-data
  labels: {app: dreamr, step: volume}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dreamr-sweep-prepare
  labels: {app: dreamr, step: prepare}
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: prepare
          image: registry.example.org/dreamr:latest
          args: [sweep, run, --network, sf-north, --minutes, "30", --episodes, "200",
                 --methods, "hhp,direct", --prepare-only, --out, /data/sweeps/sf-north]
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 3Gi}
          volumeMounts: [{name: data, mountPath: /data}]
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: dreamr-data}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dreamr-sweep
  labels: {app: dreamr, step: shards}
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimit: 48
  template:
    spec:
      restartPolicy: OnFailure
      # SIGTERM first: the episodes in flight end after their epoch, the rest are resumed.
      terminationGracePeriodSeconds: 60
      containers:
        - name: shard
          image: registry.example.org/dreamr:latest
          args: [sweep, run, --network, sf-north, --minutes, "30", --episodes, "200",
                 --methods, "hhp,direct", --shard, auto, --out, /data/sweeps/sf-north]
          env:
            - name: DREAMR_SHARD_COUNT
              value: "16"   # = completions
          resources:
            # One SUMO per worker; dreamr uses the CPUs its cgroup allows.
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 3Gi}
          volumeMounts: [{name: data, mountPath: /data}]
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: dreamr-data}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dreamr-sweep-report
  labels: {app: dreamr, step: report}
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: report
          image: registry.example.org/dreamr:latest
          command: [sh, -c]
          # The shards all wrote into one directory: merging it into itself writes
          # results.jsonl (the bytes of an unsharded run), or fails naming what is missing.
          args:
            - dreamr sweep merge /data/sweeps/sf-north --out /data/sweeps/sf-north &&
              dreamr sweep report /data/sweeps/sf-north --out /data/sweeps/sf-north/report
          volumeMounts: [{name: data, mountPath: /data}]
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: dreamr-data}
