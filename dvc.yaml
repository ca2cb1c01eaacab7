# The benchmark: dataset -> stereo depth -> online training -> offline calibration -> each condition's
# val frames (corrupted cameras + their stereo depth) -> evaluation of every model under each condition
# -> report. Which models and conditions run is set in params.yaml (`evaluate:`). Every stage runs a
# thin `reliocc` command (pipeline/) that calls the library (reliocc/, corruptions/); its deps are
# every file that command can import (tests/test_dvc_deps.py walks the imports and fails when one is
# missing) and the data it reads, and its params the keys whose values reach its outputs. A stage that
# reads the dataset depends on data/dataset/manifest.json, whose content hash covers every file of the
# tree (reliocc.data.manifest): DVC then hashes one file instead of walking 3,081 per stage (a no-op
# `dvc repro` spent most of its time there); a changed tree file still shows as the data stage's
# changed output.
stages:
  data:
    cmd: reliocc data prepare --params params.yaml --out data/dataset
    deps:
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/data/__init__.py
      - reliocc/data/camera.py
      - reliocc/data/downsample.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/preview.py
      - reliocc/data/semantickitti.py
      - reliocc/data/synthetic
      - reliocc/errors.py
      - reliocc/outputs.py
      - reliocc/schema.py
      - reliocc/seeds.py
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/data.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/base.py
      - pipeline/params/data.py
      - pipeline/params/loading.py
    params:
      - data.root
      - data.splits
      - data.synthetic
    outs:
      - data/dataset

  # Stereo depth of every train and calib frame (what training and calibration read); each
  # condition's val frames get theirs in condition@ (from the corrupted pairs).
  stereo:
    cmd: >-
      reliocc stereo dataset --params params.yaml --data data/dataset --split train --split calib
      --out data/stereo --diagnostics reports/stereo/train+calib.json
    deps:
      - data/dataset/manifest.json
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/data/__init__.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/semantickitti.py
      - reliocc/errors.py
      - reliocc/outputs.py
      - reliocc/schema.py
      - reliocc/stereo
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/loading.py
      - pipeline/stereo.py
    params:
      - stereo
    outs:
      - data/stereo
      - reports/stereo/train+calib.json:
          cache: false

  # One condition's val frames: both cameras corrupted (clean: copied), then their stereo depth.
  # A changed corruption level re-runs its condition only; a changed matcher setting re-runs every
  # condition (the corruption is redone too, ~1-2 s a condition) and the stereo stage.
  condition:
    foreach: ${evaluate.conditions}
    do:
      cmd: >-
        reliocc corrupt dataset --params params.yaml --condition ${key} --data data/dataset
        --out data/conditions/${key} --diagnostics reports/stereo/${key}.json
      deps:
        - data/dataset/manifest.json
        - corruptions/${item.corruption}.py
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/conditions
        - reliocc/data/__init__.py
        - reliocc/data/grid.py
        - reliocc/data/manifest.py
        - reliocc/data/preview.py
        - reliocc/data/semantickitti.py
        - reliocc/data/synthetic/__init__.py
        - reliocc/data/synthetic/config.py
        - reliocc/errors.py
        - reliocc/outputs.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - reliocc/stereo/__init__.py
        - reliocc/stereo/depth.py
        - reliocc/stereo/diagnostics.py
        - reliocc/stereo/geometry.py
        - reliocc/stereo/matcher.py
        - reliocc/stereo/settings.py
        - reliocc/stereo/tree.py
        - corruptions/__init__.py
        - corruptions/api.py
        - corruptions/base.py
        - corruptions/blend.py
        - corruptions/clean.py
        - corruptions/errors.py
        - corruptions/exact.py
        - corruptions/geometry.py
        - corruptions/keys.py
        - corruptions/naming.py
        - corruptions/preview.py
        - corruptions/registry.py
        - corruptions/rig.py
        - corruptions/scratch.py
        - corruptions/sensor.py
        - corruptions/torch_ops.py
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/corrupt.py
        - pipeline/groups.py
        - pipeline/options.py
        - pipeline/params/__init__.py
        - pipeline/params/base.py
        - pipeline/params/corruptions.py
        - pipeline/params/data.py
        - pipeline/params/loading.py
      params:
        - corruptions.seed
        - corruptions.backend
        - corruptions.${item.corruption}.${item.severity}
        - data.window
        - stereo
      outs:
        - data/conditions/${key}
        - reports/stereo/${key}.json:
            cache: false

  # Every online model once per training seed (train.seeds: a matrix axis; stage train@<model>-<seed>).
  train:
    matrix:
      model: ${evaluate.models}
      seed: ${train.seeds}
    cmd: >-
      reliocc train --params params.yaml --model ${item.model} --seed ${item.seed} --data data/dataset
      --stereo data/stereo --val-images data/conditions/clean --val-stereo data/conditions/clean
      --out models/seed${item.seed}/${item.model}.pt --log reports/train/seed${item.seed}/${item.model}.csv
    deps:
      - data/dataset/manifest.json
      - data/stereo
      - data/conditions/clean
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/data/__init__.py
      - reliocc/data/camera.py
      - reliocc/data/dataset.py
      - reliocc/data/downsample.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/semantickitti.py
      - reliocc/data/synthetic/__init__.py
      - reliocc/data/synthetic/config.py
      - reliocc/engine/__init__.py
      - reliocc/engine/infer.py
      - reliocc/engine/logs.py
      - reliocc/engine/settings.py
      - reliocc/engine/train.py
      - reliocc/engine/training.py
      - reliocc/errors.py
      - reliocc/layout.py
      - reliocc/losses
      - reliocc/methods
      - reliocc/metrics/__init__.py
      - reliocc/metrics/accumulators.py
      - reliocc/metrics/binning.py
      - reliocc/metrics/classwise.py
      - reliocc/metrics/definitions.py
      - reliocc/metrics/formulas.py
      - reliocc/metrics/functional.py
      - reliocc/metrics/results.py
      - reliocc/metrics/scan_states.py
      - reliocc/metrics/specs.py
      - reliocc/metrics/statistics.py
      - reliocc/metrics/validation.py
      - reliocc/metrics/voxel_views.py
      - reliocc/models
      - reliocc/outputs.py
      - reliocc/schema.py
      - reliocc/seeds.py
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/base.py
      - pipeline/params/data.py
      - pipeline/params/loading.py
      - pipeline/params/models.py
      - pipeline/train.py
    params:  # train.* but the seed list (adding a seed must not re-train the others)
      - device
      - data.window
      - data.image_size
      - data.grid_downsample
      - models.architecture
      - models.online.${item.model}
      - train.epochs
      - train.lr
      - train.final_lr_ratio
      - train.weight_decay
      - train.batch_size
      - train.grad_clip
      - train.workers
      - train.threads
      - train.cache_samples
      - train.occupancy_loss
      - train.val_every
    outs:
      - models/seed${item.seed}/${item.model}.pt
      - reports/train/seed${item.seed}/${item.model}.csv:
          cache: false

  # The extra training seeds of a few online models (train.extra_seeds: the claim's baseline and ReliOcc get
  # more seeds than the other methods; stage train_extra@<model>-<seed>), trained like train@.
  train_extra:
    matrix:
      model: ${train.extra_seeds.models}
      seed: ${train.extra_seeds.seeds}
    cmd: >-
      reliocc train --params params.yaml --model ${item.model} --seed ${item.seed} --data data/dataset
      --stereo data/stereo --val-images data/conditions/clean --val-stereo data/conditions/clean
      --out models/seed${item.seed}/${item.model}.pt --log reports/train/seed${item.seed}/${item.model}.csv
    deps:
      - data/dataset/manifest.json
      - data/stereo
      - data/conditions/clean
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/data/__init__.py
      - reliocc/data/camera.py
      - reliocc/data/dataset.py
      - reliocc/data/downsample.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/semantickitti.py
      - reliocc/data/synthetic/__init__.py
      - reliocc/data/synthetic/config.py
      - reliocc/engine/__init__.py
      - reliocc/engine/infer.py
      - reliocc/engine/logs.py
      - reliocc/engine/settings.py
      - reliocc/engine/train.py
      - reliocc/engine/training.py
      - reliocc/errors.py
      - reliocc/layout.py
      - reliocc/losses
      - reliocc/methods
      - reliocc/metrics/__init__.py
      - reliocc/metrics/accumulators.py
      - reliocc/metrics/binning.py
      - reliocc/metrics/classwise.py
      - reliocc/metrics/definitions.py
      - reliocc/metrics/formulas.py
      - reliocc/metrics/functional.py
      - reliocc/metrics/results.py
      - reliocc/metrics/scan_states.py
      - reliocc/metrics/specs.py
      - reliocc/metrics/statistics.py
      - reliocc/metrics/validation.py
      - reliocc/metrics/voxel_views.py
      - reliocc/models
      - reliocc/outputs.py
      - reliocc/schema.py
      - reliocc/seeds.py
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/base.py
      - pipeline/params/data.py
      - pipeline/params/loading.py
      - pipeline/params/models.py
      - pipeline/train.py
    params:  # train.* but the seed list (adding a seed must not re-train the others)
      - device
      - data.window
      - data.image_size
      - data.grid_downsample
      - models.architecture
      - models.online.${item.model}
      - train.epochs
      - train.lr
      - train.final_lr_ratio
      - train.weight_decay
      - train.batch_size
      - train.grad_clip
      - train.workers
      - train.threads
      - train.cache_samples
      - train.occupancy_loss
      - train.val_every
    outs:
      - models/seed${item.seed}/${item.model}.pt
      - reports/train/seed${item.seed}/${item.model}.csv:
          cache: false

  # The trivial predictors (all empty; the per-voxel training prior): fitted, not trained.
  reference:
    foreach: ${evaluate.references}
    do:
      cmd: reliocc train --params params.yaml --model ${item} --data data/dataset --out models/reference/${item}.pt
      deps:
        - data/dataset/manifest.json
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/data/__init__.py
        - reliocc/data/camera.py
        - reliocc/data/dataset.py
        - reliocc/data/downsample.py
        - reliocc/data/grid.py
        - reliocc/data/manifest.py
        - reliocc/data/semantickitti.py
        - reliocc/data/synthetic/__init__.py
        - reliocc/data/synthetic/config.py
        - reliocc/engine/__init__.py
        - reliocc/engine/infer.py
        - reliocc/engine/logs.py
        - reliocc/engine/settings.py
        - reliocc/engine/train.py
        - reliocc/engine/training.py
        - reliocc/errors.py
        - reliocc/layout.py
        - reliocc/losses
        - reliocc/methods
        - reliocc/metrics/__init__.py
        - reliocc/metrics/accumulators.py
        - reliocc/metrics/binning.py
        - reliocc/metrics/classwise.py
        - reliocc/metrics/definitions.py
        - reliocc/metrics/formulas.py
        - reliocc/metrics/functional.py
        - reliocc/metrics/results.py
        - reliocc/metrics/scan_states.py
        - reliocc/metrics/specs.py
        - reliocc/metrics/statistics.py
        - reliocc/metrics/validation.py
        - reliocc/metrics/voxel_views.py
        - reliocc/models
        - reliocc/outputs.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/groups.py
        - pipeline/options.py
        - pipeline/params/__init__.py
        - pipeline/params/base.py
        - pipeline/params/data.py
        - pipeline/params/loading.py
        - pipeline/params/models.py
        - pipeline/train.py
      params:
        - data.window
        - data.image_size
        - data.grid_downsample
      outs:
        - models/reference/${item}.pt

  # The LiDAR reference models of evaluate.lidar (the paper's Table 1: camera vs LiDAR), once per training seed: the
  # scan's voxelised occupancy (voxels/FFFFFF.bin of data/dataset, no image, no stereo) through the LiDAR network,
  # trained with the same objective and engine as the camera models; evaluated on clean only (evaluate@clean).
  train_lidar:
    matrix:
      model: ${evaluate.lidar}
      seed: ${train.seeds}
    cmd: >-
      reliocc train --params params.yaml --model ${item.model} --seed ${item.seed} --data data/dataset
      --out models/seed${item.seed}/${item.model}.pt --log reports/train/seed${item.seed}/${item.model}.csv
    deps:
      - data/dataset/manifest.json
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/data/__init__.py
      - reliocc/data/camera.py
      - reliocc/data/dataset.py
      - reliocc/data/downsample.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/semantickitti.py
      - reliocc/data/synthetic/__init__.py
      - reliocc/data/synthetic/config.py
      - reliocc/engine/__init__.py
      - reliocc/engine/infer.py
      - reliocc/engine/logs.py
      - reliocc/engine/settings.py
      - reliocc/engine/train.py
      - reliocc/engine/training.py
      - reliocc/errors.py
      - reliocc/layout.py
      - reliocc/losses
      - reliocc/methods
      - reliocc/metrics/__init__.py
      - reliocc/metrics/accumulators.py
      - reliocc/metrics/binning.py
      - reliocc/metrics/classwise.py
      - reliocc/metrics/definitions.py
      - reliocc/metrics/formulas.py
      - reliocc/metrics/functional.py
      - reliocc/metrics/results.py
      - reliocc/metrics/scan_states.py
      - reliocc/metrics/specs.py
      - reliocc/metrics/statistics.py
      - reliocc/metrics/validation.py
      - reliocc/metrics/voxel_views.py
      - reliocc/models
      - reliocc/outputs.py
      - reliocc/schema.py
      - reliocc/seeds.py
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/base.py
      - pipeline/params/data.py
      - pipeline/params/loading.py
      - pipeline/params/models.py
      - pipeline/train.py
    params:  # train.* but the seed list; no image, stereo or camera-architecture setting reaches it
      - device
      - data.grid_downsample
      - models.online.${item.model}
      - train.epochs
      - train.lr
      - train.final_lr_ratio
      - train.weight_decay
      - train.batch_size
      - train.grad_clip
      - train.workers
      - train.threads
      - train.cache_samples
      - train.occupancy_loss
      - train.val_every
    outs:
      - models/seed${item.seed}/${item.model}.pt
      - reports/train/seed${item.seed}/${item.model}.csv:
          cache: false

  # Every offline calibrator of evaluate.calibrators from one frozen pass of the calibration base
  # over the calib split (the ReliOcc ablations share the reliocc_cal section, so models.offline is
  # tracked whole anyway), once per training seed.
  calibrate:
    foreach: ${train.seeds}
    do:
      cmd: >-
        reliocc calibrate --params params.yaml --checkpoint models/seed${item}/${evaluate.calibration_base}.pt
        --data data/dataset --stereo data/stereo --out-dir models/seed${item}/offline
        --log-dir reports/calibration/seed${item}
      deps:
        - data/dataset/manifest.json
        - data/stereo
        - models/seed${item}/${evaluate.calibration_base}.pt
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/calibration
        - reliocc/classes.py
        - reliocc/data/__init__.py
        - reliocc/data/camera.py
        - reliocc/data/dataset.py
        - reliocc/data/downsample.py
        - reliocc/data/grid.py
        - reliocc/data/manifest.py
        - reliocc/data/semantickitti.py
        - reliocc/data/synthetic/__init__.py
        - reliocc/data/synthetic/config.py
        - reliocc/engine/__init__.py
        - reliocc/engine/calibration.py
        - reliocc/engine/infer.py
        - reliocc/engine/logs.py
        - reliocc/engine/settings.py
        - reliocc/engine/train.py
        - reliocc/errors.py
        - reliocc/layout.py
        - reliocc/losses/__init__.py
        - reliocc/losses/occupancy.py
        - reliocc/losses/uncertainty.py
        - reliocc/losses/weights.py
        - reliocc/methods
        - reliocc/metrics/__init__.py
        - reliocc/metrics/accumulators.py
        - reliocc/metrics/binning.py
        - reliocc/metrics/classwise.py
        - reliocc/metrics/definitions.py
        - reliocc/metrics/formulas.py
        - reliocc/metrics/functional.py
        - reliocc/metrics/results.py
        - reliocc/metrics/scan_states.py
        - reliocc/metrics/specs.py
        - reliocc/metrics/statistics.py
        - reliocc/metrics/validation.py
        - reliocc/metrics/voxel_views.py
        - reliocc/models
        - reliocc/outputs.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - corruptions/__init__.py
        - corruptions/errors.py
        - corruptions/naming.py
        - pipeline/__init__.py
        - pipeline/calibrate.py
        - pipeline/cli.py
        - pipeline/groups.py
        - pipeline/options.py
        - pipeline/params/__init__.py
        - pipeline/params/base.py
        - pipeline/params/calibration.py
        - pipeline/params/data.py
        - pipeline/params/evaluation.py
        - pipeline/params/loading.py
        - pipeline/params/models.py
      params:
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online.${evaluate.calibration_base}
        - models.offline
        - calibrate
        - evaluate.calibration_base
        - evaluate.calibrators
        - evaluate.metrics.ece_bins
      outs:
        - models/seed${item}/offline
        - reports/calibration/seed${item}:
            cache: false

  # Every model, calibrator and (clean) reference under one condition, the frames decoded once. A
  # result whose inputs did not change is kept (reliocc/engine/condition.py: fingerprints): when one
  # model is retrained, the others are not evaluated again.
  evaluate:
    foreach: ${evaluate.conditions}
    do:
      cmd: reliocc evaluate condition --params params.yaml --condition ${key}
      deps:
        - data/dataset/manifest.json
        - data/conditions/${key}
        - models
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/calibration/__init__.py
        - reliocc/calibration/config.py
        - reliocc/calibration/depts.py
        - reliocc/calibration/diris.py
        - reliocc/calibration/files.py
        - reliocc/calibration/metac.py
        - reliocc/calibration/protocol.py
        - reliocc/calibration/registry.py
        - reliocc/calibration/scores.py
        - reliocc/calibration/temps.py
        - reliocc/calibration/uncertainty_aware.py
        - reliocc/classes.py
        - reliocc/data/__init__.py
        - reliocc/data/camera.py
        - reliocc/data/dataset.py
        - reliocc/data/downsample.py
        - reliocc/data/grid.py
        - reliocc/data/manifest.py
        - reliocc/data/semantickitti.py
        - reliocc/data/synthetic/__init__.py
        - reliocc/data/synthetic/config.py
        - reliocc/engine/__init__.py
        - reliocc/engine/condition.py
        - reliocc/engine/evaluation.py
        - reliocc/engine/infer.py
        - reliocc/engine/settings.py
        - reliocc/engine/train.py
        - reliocc/errors.py
        - reliocc/imports.py
        - reliocc/layout.py
        - reliocc/losses/__init__.py
        - reliocc/losses/occupancy.py
        - reliocc/losses/uncertainty.py
        - reliocc/losses/weights.py
        - reliocc/methods
        - reliocc/metrics/__init__.py
        - reliocc/metrics/accumulators.py
        - reliocc/metrics/binning.py
        - reliocc/metrics/classwise.py
        - reliocc/metrics/definitions.py
        - reliocc/metrics/formulas.py
        - reliocc/metrics/functional.py
        - reliocc/metrics/results.py
        - reliocc/metrics/scan_states.py
        - reliocc/metrics/specs.py
        - reliocc/metrics/statistics.py
        - reliocc/metrics/validation.py
        - reliocc/metrics/voxel_views.py
        - reliocc/models
        - reliocc/outputs.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - corruptions/__init__.py
        - corruptions/errors.py
        - corruptions/naming.py
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/display.py
        - pipeline/evaluate.py
        - pipeline/evaluate_condition.py
        - pipeline/groups.py
        - pipeline/options.py
        - pipeline/params/__init__.py
        - pipeline/params/base.py
        - pipeline/params/calibration.py
        - pipeline/params/data.py
        - pipeline/params/evaluation.py
        - pipeline/params/loading.py
        - pipeline/params/models.py
      params:
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online
        - train.seeds
        - train.extra_seeds
        - evaluate
        - calibrate.resamples  # clean: the resampled calibrators' heads (read, not used, by the other conditions)
      outs:
        - reports/metrics/${key}:
            cache: false
            persist: true
        - artifacts/samples/${key}:
            persist: true
        - artifacts/states/${key}:
            persist: true

  # The attribution variants of a condition (report.attribution): its corrupted images with the clean stereo
  # depth, then the clean images with its stereo depth, for report.attribution.models and every training seed of
  # theirs (reports/metrics/<K>@clean-stereo/..., <K>@clean-images/...): what part of a drop each input causes.
  attribution:
    foreach: ${report.attribution.conditions}
    do:
      cmd: >-
        reliocc evaluate condition --params params.yaml --condition ${item} --variant clean-stereo
        && reliocc evaluate condition --params params.yaml --condition ${item} --variant clean-images
      deps:
        - data/dataset/manifest.json
        - data/conditions/${item}
        - data/conditions/clean
        - models
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/calibration/__init__.py
        - reliocc/calibration/config.py
        - reliocc/calibration/depts.py
        - reliocc/calibration/diris.py
        - reliocc/calibration/files.py
        - reliocc/calibration/metac.py
        - reliocc/calibration/protocol.py
        - reliocc/calibration/registry.py
        - reliocc/calibration/scores.py
        - reliocc/calibration/temps.py
        - reliocc/calibration/uncertainty_aware.py
        - reliocc/classes.py
        - reliocc/data/__init__.py
        - reliocc/data/camera.py
        - reliocc/data/dataset.py
        - reliocc/data/downsample.py
        - reliocc/data/grid.py
        - reliocc/data/manifest.py
        - reliocc/data/semantickitti.py
        - reliocc/data/synthetic/__init__.py
        - reliocc/data/synthetic/config.py
        - reliocc/engine/__init__.py
        - reliocc/engine/condition.py
        - reliocc/engine/evaluation.py
        - reliocc/engine/infer.py
        - reliocc/engine/settings.py
        - reliocc/engine/train.py
        - reliocc/errors.py
        - reliocc/imports.py
        - reliocc/layout.py
        - reliocc/losses/__init__.py
        - reliocc/losses/occupancy.py
        - reliocc/losses/uncertainty.py
        - reliocc/losses/weights.py
        - reliocc/methods
        - reliocc/metrics/__init__.py
        - reliocc/metrics/accumulators.py
        - reliocc/metrics/binning.py
        - reliocc/metrics/classwise.py
        - reliocc/metrics/definitions.py
        - reliocc/metrics/formulas.py
        - reliocc/metrics/functional.py
        - reliocc/metrics/results.py
        - reliocc/metrics/scan_states.py
        - reliocc/metrics/specs.py
        - reliocc/metrics/statistics.py
        - reliocc/metrics/validation.py
        - reliocc/metrics/voxel_views.py
        - reliocc/models
        - reliocc/outputs.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - corruptions/__init__.py
        - corruptions/errors.py
        - corruptions/naming.py
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/display.py
        - pipeline/evaluate.py
        - pipeline/evaluate_condition.py
        - pipeline/groups.py
        - pipeline/options.py
        - pipeline/params/__init__.py
        - pipeline/params/base.py
        - pipeline/params/calibration.py
        - pipeline/params/data.py
        - pipeline/params/evaluation.py
        - pipeline/params/loading.py
        - pipeline/params/models.py
      params:
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online
        - train.seeds
        - train.extra_seeds
        - evaluate
        - report.attribution
      outs:
        - reports/metrics/${item}@clean-stereo:
            cache: false
            persist: true
        - reports/metrics/${item}@clean-images:
            cache: false
            persist: true
        - artifacts/states/${item}@clean-stereo:
            persist: true
        - artifacts/states/${item}@clean-images:
            persist: true

  # Every external model of evaluate.external under every condition (stage external@model<i>-<condition>): its
  # command writes official-format predictions of the condition's frames (or its in-process predictor runs on
  # them), scored like the built-in models into reports/external/<condition>/<name>.json and .npz (states).
  external:
    matrix:
      model: ${evaluate.external}
      condition: ${evaluate.conditions}
    cmd: reliocc evaluate external --params params.yaml --model ${item.model.name} --condition ${item.condition}
    deps:
      - data/dataset/manifest.json
      - data/conditions/${item.condition}
      - ${item.model.deps}
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/calibration/__init__.py
      - reliocc/calibration/config.py
      - reliocc/classes.py
      - reliocc/data/__init__.py
      - reliocc/data/camera.py
      - reliocc/data/dataset.py
      - reliocc/data/downsample.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/semantickitti.py
      - reliocc/data/synthetic/__init__.py
      - reliocc/data/synthetic/config.py
      - reliocc/engine/__init__.py
      - reliocc/engine/external.py
      - reliocc/engine/infer.py
      - reliocc/engine/settings.py
      - reliocc/errors.py
      - reliocc/layout.py
      - reliocc/losses/__init__.py
      - reliocc/losses/weights.py
      - reliocc/methods/__init__.py
      - reliocc/methods/base.py
      - reliocc/methods/references.py
      - reliocc/metrics/__init__.py
      - reliocc/metrics/accumulators.py
      - reliocc/metrics/binning.py
      - reliocc/metrics/classwise.py
      - reliocc/metrics/definitions.py
      - reliocc/metrics/external.py
      - reliocc/metrics/formulas.py
      - reliocc/metrics/functional.py
      - reliocc/metrics/label_predictions.py
      - reliocc/metrics/results.py
      - reliocc/metrics/scan_states.py
      - reliocc/metrics/specs.py
      - reliocc/metrics/statistics.py
      - reliocc/metrics/validation.py
      - reliocc/metrics/voxel_views.py
      - reliocc/models/__init__.py
      - reliocc/models/outputs.py
      - reliocc/outputs.py
      - reliocc/schema.py
      - reliocc/seeds.py
      - corruptions/__init__.py
      - corruptions/errors.py
      - corruptions/naming.py
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/display.py
      - pipeline/evaluate.py
      - pipeline/evaluate_external.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/base.py
      - pipeline/params/data.py
      - pipeline/params/evaluation.py
      - pipeline/params/loading.py
    params:
      - device
      - data.window
      - data.image_size
      - data.grid_downsample
      - evaluate.external
      - evaluate.metrics
      - evaluate.states
    outs:
      - artifacts/predictions/${item.model.name}/${item.condition}
      - reports/external/${item.condition}/${item.model.name}.json:
          cache: false
      - reports/external/${item.condition}/${item.model.name}.npz:
          cache: false

  report:
    cmd: >-
      reliocc corrupt preview data/dataset artifacts/corruption_preview.png --params params.yaml
      --panel-width 400 --frames 2 --model-zoom 2
      && reliocc report --params params.yaml --metrics reports/metrics --train-logs reports/train
      --calibration-logs reports/calibration --stereo reports/stereo --samples artifacts/samples
      --states artifacts/states --external reports/external --data data/dataset --preview artifacts/corruption_preview.png
      --notes docs/reading.md --out reports
    deps:
      - docs/reading.md
      - reports/external
      - reports/metrics
      - reports/train
      - reports/calibration
      - reports/stereo
      - artifacts/samples
      - artifacts/states
      - data/dataset/manifest.json
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/calibration/__init__.py
      - reliocc/calibration/config.py
      - reliocc/classes.py
      - reliocc/conditions
      - reliocc/data/__init__.py
      - reliocc/data/grid.py
      - reliocc/data/manifest.py
      - reliocc/data/preview.py
      - reliocc/data/semantickitti.py
      - reliocc/data/synthetic/__init__.py
      - reliocc/data/synthetic/config.py
      - reliocc/engine/__init__.py
      - reliocc/engine/settings.py
      - reliocc/errors.py
      - reliocc/layout.py
      - reliocc/losses/__init__.py
      - reliocc/losses/weights.py
      - reliocc/methods/__init__.py
      - reliocc/methods/base.py
      - reliocc/methods/references.py
      - reliocc/metrics/__init__.py
      - reliocc/metrics/bootstrap.py
      - reliocc/metrics/definitions.py
      - reliocc/metrics/formulas.py
      - reliocc/metrics/scan_states.py
      - reliocc/metrics/specs.py
      - reliocc/metrics/student_t.py
      - reliocc/outputs.py
      - reliocc/report
      - reliocc/schema.py
      - reliocc/seeds.py
      - reliocc/stereo/__init__.py
      - reliocc/stereo/depth.py
      - reliocc/stereo/diagnostics.py
      - reliocc/stereo/geometry.py
      - reliocc/stereo/matcher.py
      - reliocc/stereo/settings.py
      - reliocc/stereo/tree.py
      - corruptions
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/corrupt.py
      - pipeline/groups.py
      - pipeline/options.py
      - pipeline/params/__init__.py
      - pipeline/params/base.py
      - pipeline/params/corruptions.py
      - pipeline/params/data.py
      - pipeline/params/evaluation.py
      - pipeline/params/loading.py
      - pipeline/report.py
    params:
      - report
      - evaluate
      - corruptions
      - data.image_size
      - train.seeds
      - train.extra_seeds
    outs:
      - artifacts/corruption_preview.png
      - reports/README.md:
          cache: false
      - reports/figures:
          cache: false
      - reports/summary.json:
          cache: false
    # `dvc metrics show` / `dvc metrics diff`: one small flat file per (condition, head), the paper's six
    # columns in percent with their intervals (reliocc/report/headline.py); everything else is a plain output.
    metrics:
      - reports/headline:
          cache: false

# `dvc plots show` / `dvc plots diff`: the report's PNGs, so the page needs no network (DVC's vega
# plots load their scripts from a CDN). The per-epoch numbers stay in reports/train/*.csv.
plots:
  - reports/figures/training_online.png
  - reports/figures/training_offline.png
  - reports/figures/robustness_semantic.png
  - reports/figures/robustness_geometric.png
  - reports/figures/reliability_diagrams.png
  - reports/figures/rejection_curves.png
  - reports/figures/error_uncertainty_maps.png
  - reports/figures/corruption_preview.png
