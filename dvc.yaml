# The benchmark: dataset -> online training -> offline calibration -> corrupted val frames ->
# evaluation of every (model, condition) -> report. Which models and conditions run is set in
# params.yaml (`evaluate:`). Every stage runs a thin `reliocc` command (pipeline/) that calls the
# library (reliocc/, corruptions/); each lists the params it reads and the folders it imports.
stages:
  data:
    cmd: reliocc data prepare --params params.yaml --out data/dataset
    deps:
      - pipeline/data.py
      - reliocc/data
      - reliocc/classes.py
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
        - pipeline/train.py
        - reliocc/data
        - reliocc/models
        - reliocc/losses
        - reliocc/engine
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
        - pipeline/train.py
        - pipeline/evaluate_model.py
        - reliocc/data
        - reliocc/models
        - reliocc/engine
        - reliocc/metrics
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
        reliocc calibrate --params params.yaml --method ${item} --checkpoint models/baseline.pt
        --data data/dataset --out models/offline/${item}.pt --log reports/train/${item}.csv
      deps:
        - data/dataset
        - models/baseline.pt
        - pipeline/calibrate.py
        - reliocc/calibration
        - reliocc/data
        - reliocc/models
        - reliocc/engine
      params:
        - seed
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - models.architecture
        - models.online.baseline
        # the three reliocc_cal ablations read the reliocc_cal section: the whole section is tracked
        - models.offline
        - calibrate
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
        - pipeline/corrupt.py
        - pipeline/corrupt_io.py
        - corruptions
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
      - pipeline/evaluate_model.py
      - reliocc/data
      - reliocc/models
      - reliocc/engine
      - reliocc/metrics
    params:
      - device
      - data.window
      - data.image_size
      - data.grid_downsample
      - models.online.${item.model}
      - evaluate.batch_size
      - evaluate.metrics
      - evaluate.save_samples
    metrics:
      - reports/metrics/${item.model}/${item.condition}.json:
          cache: false
    outs:
      - artifacts/samples/${item.model}/${item.condition}.npz

  # The offline calibrators share one forward pass of the frozen baseline per condition; each
  # calibrator still gets its own metrics file reports/metrics/offline/<condition>/<method>.json.
  evaluate_calibrated:
    foreach: ${evaluate.conditions}
    do:
      cmd: >-
        reliocc evaluate calibrated --params params.yaml --checkpoint models/baseline.pt
        --data data/dataset --images data/corrupted/${key} --condition ${key}
        --out-dir reports/metrics/offline/${key} --samples-dir artifacts/samples/offline/${key}
      deps:
        - data/dataset
        - data/corrupted/${key}
        - models/baseline.pt
        - models/offline
        - pipeline/evaluate_calibrated.py
        - reliocc/calibration
        - reliocc/data
        - reliocc/models
        - reliocc/engine
        - reliocc/metrics
      params:
        - device
        - data.window
        - data.image_size
        - data.grid_downsample
        - evaluate.calibrators
        - evaluate.batch_size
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
      - pipeline/report.py
      - pipeline/corrupt.py
      - pipeline/corrupt_io.py
      - reliocc/report
      - corruptions
    params:
      - report
      - evaluate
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
