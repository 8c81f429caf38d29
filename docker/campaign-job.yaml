# A campaign over N shards as a Kubernetes Indexed Job, then one merge Job.
#
#   kubectl apply -f docker/campaign-job.yaml   # both Jobs
#   kubectl wait --for=condition=complete job/flqr-campaign-merge --timeout=2h
#
# Each pod gets JOB_COMPLETION_INDEX (0..completions-1) from the Job
# controller; `campaign --shards N` reads it and flies conditions
# [i n / N, (i + 1) n / N) into /results/shards/<i>. The merge (the second
# document) joins the shards into /results/merged: the same runs.csv,
# summary.json and plots one unsharded run writes, or an error naming a
# missing shard or one of another spec; it waits for every shard's
# shard.json (written last) before it starts. Keep `completions` equal to the
# --shards count. The claim `flqr-results` must be ReadWriteMany (NFS, CephFS,
# a cloud file store) so every pod sees the same folder. The image is the one
# docker/build-offline.sh (or docker/Dockerfile) builds; push it to a registry
# the cluster can pull from and change `image` to that name.
#
# A spec file: put it in a ConfigMap (kubectl create configmap flqr-spec
# --from-file=spec.json) and add `--spec /spec/spec.json` with a volume.
# tests/docker runs every pod of this file's Job and the merge with docker, as
# the cluster would, and compares the result with one unsharded run.
apiVersion: batch/v1
kind: Job
metadata:
  name: flqr-campaign
  labels:
    app: fuzzy-lqr-sitl
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    metadata:
      labels:
        app: fuzzy-lqr-sitl
    spec:
      restartPolicy: Never
      securityContext:
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: shard
          image: fuzzy-lqr-sitl:latest
          imagePullPolicy: IfNotPresent
          args:
            - campaign
            - --shards
            - "8"
            - --threads
            - "1"
            - --conditions
            - "2000"
            - --out
            - /results/shards/$(JOB_COMPLETION_INDEX)
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              memory: 512Mi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: flqr-results
---
apiVersion: batch/v1
kind: Job
metadata:
  name: flqr-campaign-merge
  labels:
    app: fuzzy-lqr-sitl
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsUser: 10001
        fsGroup: 10001
      initContainers:
        # waits until every shard has written its shard.json
        - name: wait-for-shards
          image: fuzzy-lqr-sitl:latest
          imagePullPolicy: IfNotPresent
          command:
            - sh
            - -c
            - 'until [ "$(ls /results/shards/*/shard.json 2>/dev/null | wc -l)" -ge 8 ]; do sleep 10; done'
          volumeMounts:
            - name: results
              mountPath: /results
      containers:
        - name: merge
          image: fuzzy-lqr-sitl:latest
          imagePullPolicy: IfNotPresent
          command:
            - sh
            - -c
            - fuzzy-lqr-sitl campaign merge --out /results/merged /results/shards/*
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: flqr-results
