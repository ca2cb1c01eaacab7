# The benchmark: dataset -> online training -> offline calibration -> corrupted val frames ->
# evaluation of every (model, condition) -> report. Which models and conditions run is set in
# params.yaml (`evaluate:`). Every stage runs a thin `reliocc` command (pipeline/) that calls the
# library (reliocc/, corruptions/); its deps are every file that command can import
# (tests/test_dvc_deps.py walks the imports and fails when one is missing) and the data it reads,
# and its params exactly the keys whose values reach its outputs.
stages:
  data:
    cmd: reliocc data prepare --params params.yaml --out data/dataset
    deps:
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/options.py
      - pipeline/data.py
      - pipeline/params
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/errors.py
      - reliocc/schema.py
      - reliocc/data
    params:
      - data.root
      - data.splits
      - data.synthetic
    outs:
      - data/dataset

  train:
    foreach: ${evaluate.models}
    do:
      cmd: >-
        reliocc train --params params.yaml --model ${item} --data data/dataset
        --out models/${item}.pt --log reports/train/${item}.csv
      deps:
        - data/dataset
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/options.py
        - pipeline/train.py
        - pipeline/params
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/errors.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - reliocc/calibration/__init__.py
        - reliocc/calibration/config.py
        - reliocc/data
        - reliocc/engine
        - reliocc/losses
        - reliocc/models
      params:
        - seed
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online.${item}
        - train
      outs:
        - models/${item}.pt
        - reports/train/${item}.csv:
            cache: false

  reference:
    foreach: ${evaluate.references}
    do:
      cmd: >-
        reliocc train --params params.yaml --model ${item} --data data/dataset --out models/${item}.pt
        && reliocc evaluate model --params params.yaml --model ${item} --checkpoint models/${item}.pt
        --data data/dataset --condition clean --out reports/metrics/${item}/clean.json
      deps:
        - data/dataset
        - corruptions
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/options.py
        - pipeline/display.py
        - pipeline/train.py
        - pipeline/evaluate.py
        - pipeline/evaluate_model.py
        - pipeline/params
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/errors.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - reliocc/calibration
        - reliocc/data
        - reliocc/engine
        - reliocc/losses
        - reliocc/metrics
        - reliocc/models
      params:
        - data.window
        - data.image_size
        - data.grid_downsample
        - evaluate.metrics
      outs:
        - models/${item}.pt
      metrics:
        - reports/metrics/${item}/clean.json:
            cache: false

  calibrate:
    foreach: ${evaluate.calibrators}
    do:
      cmd: >-
        reliocc calibrate --params params.yaml --method ${item}
        --checkpoint models/${evaluate.calibration_base}.pt --data data/dataset
        --out models/offline/${item}.pt --log reports/train/${item}.csv
      deps:
        - data/dataset
        - models/${evaluate.calibration_base}.pt
        - corruptions
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/options.py
        - pipeline/calibrate.py
        - pipeline/params
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/errors.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - reliocc/calibration
        - reliocc/data
        - reliocc/engine
        - reliocc/losses
        - reliocc/metrics
        - reliocc/models
      params:
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online.${evaluate.calibration_base}
        # the three reliocc_cal ablations read the reliocc_cal section: the whole section is tracked
        - models.offline
        - calibrate
        - evaluate.calibration_base
        - evaluate.metrics.ece_bins
      outs:
        - models/offline/${item}.pt
        - reports/train/${item}.csv:
            cache: false

  corrupt:
    foreach: ${evaluate.conditions}
    do:
      cmd: >-
        reliocc corrupt dataset --params params.yaml --condition ${key} --data data/dataset
        --out data/corrupted/${key}
      deps:
        - data/dataset
        - corruptions
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/options.py
        - pipeline/corrupt.py
        - pipeline/params
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/errors.py
        - reliocc/schema.py
        - reliocc/data
      params:
        - corruptions.seed
        - ${item}
        - data.window
      outs:
        - data/corrupted/${key}

  evaluate:
    matrix:
      model: ${evaluate.models}
      condition: ${evaluate.conditions}
    cmd: >-
      reliocc evaluate model --params params.yaml --model ${item.model} --checkpoint models/${item.model}.pt
      --data data/dataset --images data/corrupted/${item.condition} --condition ${item.condition}
      --out reports/metrics/${item.model}/${item.condition}.json
      --samples-out artifacts/samples/${item.model}/${item.condition}.npz
    deps:
      - data/dataset
      - data/corrupted/${item.condition}
      - models/${item.model}.pt
      - corruptions
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/options.py
      - pipeline/display.py
      - pipeline/evaluate.py
      - pipeline/evaluate_model.py
      - pipeline/params
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/errors.py
      - reliocc/schema.py
      - reliocc/seeds.py
      - reliocc/calibration
      - reliocc/data
      - reliocc/engine
      - reliocc/losses
      - reliocc/metrics
      - reliocc/models
    params:
      - seed
      - device
      - data.window
      - data.image_size
      - data.grid_downsample
      - models.architecture
      - models.online.${item.model}
      - evaluate.metrics
      - evaluate.save_samples
    metrics:
      - reports/metrics/${item.model}/${item.condition}.json:
          cache: false
    outs:
      - artifacts/samples/${item.model}/${item.condition}.npz

  # The offline calibrators share one forward pass of the frozen network per condition; each
  # calibrator still gets its own metrics file reports/metrics/offline/<condition>/<method>.json.
  evaluate_calibrated:
    foreach: ${evaluate.conditions}
    do:
      cmd: >-
        reliocc evaluate calibrated --params params.yaml --checkpoint models/${evaluate.calibration_base}.pt
        --calibrators-dir models/offline --data data/dataset --images data/corrupted/${key} --condition ${key}
        --out-dir reports/metrics/offline/${key} --samples-dir artifacts/samples/offline/${key}
      deps:
        - data/dataset
        - data/corrupted/${key}
        - models/${evaluate.calibration_base}.pt
        - models/offline
        - corruptions
        - pipeline/__init__.py
        - pipeline/cli.py
        - pipeline/options.py
        - pipeline/display.py
        - pipeline/evaluate.py
        - pipeline/evaluate_calibrated.py
        - pipeline/params
        - reliocc/__init__.py
        - reliocc/atomic.py
        - reliocc/classes.py
        - reliocc/errors.py
        - reliocc/schema.py
        - reliocc/seeds.py
        - reliocc/calibration
        - reliocc/data
        - reliocc/engine
        - reliocc/losses
        - reliocc/metrics
        - reliocc/models
      params:
        - seed
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online.${evaluate.calibration_base}
        - evaluate.calibration_base
        - evaluate.calibrators
        - evaluate.metrics
        - evaluate.save_samples
      metrics:
        - reports/metrics/offline/${key}:
            cache: false
      outs:
        - artifacts/samples/offline/${key}

  report:
    cmd: >-
      reliocc corrupt preview data/dataset reports/figures/corruption_preview.png --params params.yaml
      --panel-width 400
      && reliocc report --params params.yaml --metrics reports/metrics --train-logs reports/train
      --samples artifacts/samples --data data/dataset --preview reports/figures/corruption_preview.png
      --notes docs/reading.md --out reports
    deps:
      - docs/reading.md
      - reports/metrics
      - reports/train
      - artifacts/samples
      - data/dataset
      - corruptions
      - pipeline/__init__.py
      - pipeline/cli.py
      - pipeline/options.py
      - pipeline/corrupt.py
      - pipeline/report.py
      - pipeline/params
      - reliocc/__init__.py
      - reliocc/atomic.py
      - reliocc/classes.py
      - reliocc/errors.py
      - reliocc/schema.py
      - reliocc/calibration/__init__.py
      - reliocc/calibration/config.py
      - reliocc/data
      - reliocc/models/__init__.py
      - reliocc/models/config.py
      - reliocc/report
    params:
      - report
      - evaluate
      - corruptions
    outs:
      - reports/README.md:
          cache: false
      - reports/figures:
          cache: false
    metrics:
      - reports/summary.json:
          cache: false

# `dvc plots show` / `dvc plots diff`: the report's PNGs, so the page needs no network (DVC's vega
# plots load their scripts from a CDN). The training curves are in training_*.png; the per-epoch
# numbers stay in reports/train/*.csv.
plots:
  - reports/figures/training_online.png
  - reports/figures/training_offline.png
  - reports/figures/robustness_semantic.png
  - reports/figures/robustness_geometric.png
  - reports/figures/reliability_diagrams.png
  - reports/figures/rejection_curves.png
  - reports/figures/error_uncertainty_maps.png
  - reports/figures/corruption_preview.png
