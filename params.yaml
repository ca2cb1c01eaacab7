# The single source of values for every stage and command. Units: metres, pixels, seconds.
# Each section is validated (unknown keys rejected) by pipeline/params/<section>.py.
seed: 0                     # master seed of training; data and corruptions have their own
device: auto                # auto = cuda when torch sees a GPU, else cpu

# ---------------------------------------------------------------- data (issue: foundation)
data:
  root: null                # a real SemanticKITTI `dataset/` folder (holding sequences/); null = synthetic world
  synthetic_dir: data/synthetic
  window: 4                 # previous frames per sample (the paper: current + 4)
  image_size: [320, 96]     # W, H fed to the models (KITTI 1220x370 crop, scaled)
  grid_downsample: 2        # model grid = stored grid / this; labels by the SemanticKITTI 1:N rule
  splits:                   # sequences per split of a real tree (paper: val 08; calib held out of train)
    train: ["00", "01", "02", "03", "04", "05", "06", "07", "09"]
    calib: ["10"]
    val: ["08"]
  synthetic:
    seed: 0
    sequences: {train: 6, calib: 2, val: 2}
    frames_per_sequence: 60
    label_every: 5
    image_width: 610
    image_height: 185
    grid: [128, 128, 16]    # same extent as SemanticKITTI (51.2 x 51.2 x 6.4 m) at 0.4 m
    workers: 2

# ---------------------------------------------------------------- corruptions (issue: corruptions)
corruptions:
  seed: 0
  tables: {}

# ---------------------------------------------------------------- models (issue: models)
models:
  architecture: {}
  online: {}
  offline: {}

train:
  epochs: 10
  lr: 0.002
  weight_decay: 0.0001
  batch_size: 2
  grad_clip: 5.0
  workers: 0
  threads: 2

calibrate:
  epochs: 20
  lr: 0.001
  batch_size: 2

# ---------------------------------------------------------------- evaluation and report (issue: pipeline)
evaluate:
  models: [baseline, reliocc]
  conditions: [clean]
  batch_size: 2
  metrics:
    ece_bins: 15            # the paper's M = 15 equal-width bins
    prr_bins: 10000         # confidence histogram for PRR: within 1e-4 of the exact sort
  save_samples: 2

report:
  figure_dpi: 110
