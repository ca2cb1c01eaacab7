# Tiny profile: every command and the whole pipeline in a few minutes on 2 cores (tests and CI use it).
# Each section is validated (unknown keys rejected) by pipeline/params/<section>.py.
device: auto                # auto = cuda when torch sees a GPU, else cpu

# ---------------------------------------------------------------- data (issue: foundation)
data:
  root: null                # a real SemanticKITTI `dataset/` folder (holding sequences/); null = synthetic world
  synthetic_dir: data/synthetic  # where `reliocc data generate` writes the synthetic tree by default
  window: 4                 # previous frames per sample (the paper: current + 4)
  image_size: [320, 96]     # W, H fed to the models (KITTI 1220x370 crop, scaled); tiny renders at this size
  grid_downsample: 2        # model grid = stored grid / this (tiny: 64x64x8 -> 32x32x4); SemanticKITTI 1:N rule
  workers: 2                # processes generating the synthetic world; the output is the same for any number
  splits:                   # sequences per split of a real tree (paper: val 08; calib held out of train)
    train: ["00", "01", "02", "03", "04", "05", "06", "07", "09"]
    calib: ["10"]
    val: ["08"]
  synthetic:                # the embedded street world (docs/dataset.md)
    seed: 0               # data seed: sequence i of a split draws from SeedSequence(seed, (split, i, stream))
    sequences: {train: 2, calib: 1, val: 2}  # one street each; the fewest that exercise every split (two val clusters)
    frames_per_sequence: {train: 15, calib: 15, val: 8}  # tiny: 3 labelled frames per train/calib street, one per val street
    label_every: 5          # a labelled frame every 5 frames, as SemanticKITTI
    first_label: {train: 4, calib: 4, val: 7}  # every labelled frame has data.window earlier frames
    image_width: 320        # rendered size = the model input, so no resizing cost in tests
    image_height: 96
    grid: [64, 64, 8]       # stored grid over SemanticKITTI's 51.2 x 51.2 x 6.4 m at 0.8 m (a multiple of the 0.2 m lattice)
    sweep_step_m: 4.0       # LiDAR poses every 4 m along the drive decide the valid voxels

# ---------------------------------------------------------------- corruptions (issue: corruptions)
corruptions:               # the same levels as params.yaml: corrupting costs little, and tiny runs exercise the defaults
  # The paper's four out-of-domain conditions (after Dong et al. CVPR 2023) and snow (ours: defined
  # here, not in evaluate.conditions, so the default run keeps the paper's four), each a mapping of
  # severity name -> level; add levels freely (names: lowercase, digits, '_'). Conditions are
  # `clean` and `<corruption>-<severity>`. Rule for the defaults: weak = level 2 and strong =
  # level 5 of the 5-level anchor tables (RoboBEV's easy / hard); docs/corruptions.md has the reasons.
  seed: 0                   # corruption draws are keyed by (seed, corruption, severity, sequence, frame[, camera])
  backend: opencv           # opencv (numpy reference) or kornia (torch; on CUDA when device resolves to it): equal within 2/255
  clean:                    # the clean condition's one level: no parameters (its frames are copied byte for byte)
    none: {}
  frame_drop:               # sensor failure: each stored frame lost independently
    weak:
      probability: 0.3333333333333333  # RoboBEV FrameLost level 2 (easy): s/6 = 1/3; inside MultiCorrupt's 0.2..0.6
      mode: black           # lost frame -> zeros, as RoboBEV and MultiCorrupt (`stale` repeats the last kept frame)
      per_camera: false     # false: a lost rig frame (both cameras drop together); true: each camera drops on its own (RoboBEV FrameLost)
    strong:
      probability: 0.8333333333333334  # RoboBEV FrameLost level 5 (hard): 5/6
      mode: black
      per_camera: false     # false: a lost rig frame (both cameras drop together); true: each camera drops on its own (RoboBEV FrameLost)
  sunlight:                 # low sun in the frame: white core + glare halo + veiling glare + ghost flares
    weak:
      centre_u: [0.25, 0.75]  # sun x / W, per sequence: 3D_Corruptions_AD draws U(0.25, 0.75) W
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      centre_v: [0.30, 0.45]  # sun y / H, per sequence: 3D_Corruptions_AD draws U(0.30, 0.45) H (above the horizon)
      sun_sigma: 0.025      # Gaussian sigma / W: 3D_Corruptions_AD level 2, 40 px at 1600 px width
      core_gain: 1.5        # peak before clipping: 3D_Corruptions_AD's 1.5, a white core inside ~0.9 sigma
      halo_strength: 0.35   # glare light at the sun (0..1), 1/(1 + (r/R)^2) fall-off (Stiles-Holladay 1/theta^2)
      halo_radius: 3.0      # R in sun sigmas: the halo reaches ~3x the disc, a bloom not a spot
      veil: 0.06            # uniform veiling glare (0..1): contrast loss of a few percent, like a clean lens
      ghosts: [1, 2]        # ghost flares on the sun-centre line: 3D_Corruptions_AD draws 1
      ghost_radius: [0.01, 0.03]  # / W
      ghost_alpha: [0.10, 0.25]   # ghost light: 3D_Corruptions_AD blends its ghost at 0.2..0.5 of a dim colour
      colour: [1.0, 0.96, 0.88]   # warm white of a low sun (~4500 K) for halo and veil
    strong:
      centre_u: [0.25, 0.75]
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      centre_v: [0.30, 0.45]
      sun_sigma: 0.04375    # 3D_Corruptions_AD level 5, 70 px at 1600 px width
      core_gain: 1.5
      halo_strength: 0.6    # stronger bloom: with the veil it lifts ~1/6 of the frame more than half-way to white
      halo_radius: 3.0
      veil: 0.18            # veiling glare of a dirty windscreen: contrast down by ~1/5 everywhere
      ghosts: [3, 5]        # several ghosts, as albumentations' 6..10 circles but fewer and larger
      ghost_radius: [0.015, 0.05]
      ghost_alpha: [0.15, 0.35]
      colour: [1.0, 0.96, 0.88]
  fog:                      # Koschmieder: I = J t + A (1 - t), t = exp(-beta l), l = distance along the ray
    weak:
      beta_per_m: 0.01      # Foggy Cityscapes / Hahner level 2: visibility 3/beta = 300 m (t = 0.61 at 50 m)
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      airlight: [0.75, 0.85]  # airlight grey (0..1), per sequence; Foggy Cityscapes estimates A from the bright sky
      fallback_camera_height_m: 1.65   # no depth: flat road seen from KITTI's camera height (1.73 m velodyne - 0.08 m)
      fallback_max_distance_m: 80.0    # no depth: horizon and above put at 80 m (KITTI's useful camera range)
    strong:
      beta_per_m: 0.06      # Hahner level 5: visibility 50 m, the depth of our scenes (t = 0.05 at 50 m)
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      airlight: [0.80, 0.90]  # denser fog scatters more: a brighter veil
      fallback_camera_height_m: 1.65
      fallback_max_distance_m: 80.0
  rain:                     # rain veil (extinction, overcast light, lens haze) + streaks at several depths
    weak:
      rain_rate_mm_h: 10.0  # heavy rain (> 7.6 mm/h); veil extinction 0.312 R^0.67 /km (rain-rendering) = 1.5e-3 /m
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      illumination: 0.85    # overcast gain; 3D_Corruptions_AD darkens to 0.7 at every level, we keep 0.7 for strong
      airlight: [0.50, 0.60]  # veil / overcast sky grey (0..1), per sequence: darker than a clear sky
      lens_haze: 0.10       # blend towards the veil grey by water on the lens (3D_Corruptions_AD blends 30 %)
      streak_density: 1000.0  # streaks per megapixel, shared by the layers (~110 on 610x185): like 3D_Corruptions_AD level 2
      streak_length: [0.05, 0.10]  # nearest-layer streak / H; farther layers shorter by d0/d
      angle_deg: 10.0       # fall within +-10 deg of vertical, one angle per sequence (imgaug: +-15 deg)
      streak_alpha: 0.45    # opacity of a nearest-layer streak; farther layers fade by sqrt(d0/d)
      streak_brightness: 0.78  # streak grey: albumentations' and kornia's 200/255
      blur_sigma: 0.0008    # streak blur / W (1 px at 1220 px width)
      layer_distances_m: [1.5, 4.0, 10.0]  # streak layers; hidden where the scene is nearer
      fallback_camera_height_m: 1.65
      fallback_max_distance_m: 80.0
    strong:
      rain_rate_mm_h: 50.0  # violent rain (>= 50 mm/h); extinction 4.3e-3 /m (t = 0.81 at 50 m)
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      illumination: 0.70    # 3D_Corruptions_AD: V rescaled to 0.7; albumentations brightness_coefficient 0.7
      airlight: [0.42, 0.52]
      lens_haze: 0.30       # 3D_Corruptions_AD's 30 % blend towards grey
      streak_density: 3000.0  # 3x weak, as 3D_Corruptions_AD level 5 density 0.20-0.25 vs level 2 0.06-0.10
      streak_length: [0.10, 0.20]  # heavier drops fall faster: twice the weak length
      angle_deg: 20.0       # wind of a storm
      streak_alpha: 0.50
      streak_brightness: 0.78
      blur_sigma: 0.0015    # ~2 px at 1220 px width
      layer_distances_m: [1.5, 4.0, 10.0]
      fallback_camera_height_m: 1.65
      fallback_max_distance_m: 80.0
  snow:                     # snowfall veil (extinction, flat light) + defocused flakes at several depths (not in evaluate.conditions)
    weak:
      visibility_m: 1000.0  # light-moderate snow: FMH-1 light >= 3/4 mi (1.2 km), heavy <= 1/4 mi (0.4 km); beta = 3/V = 3e-3 /m
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      airlight: [0.78, 0.88]  # bright snow veil / overcast sky grey (0..1), per sequence: brighter than rain's
      contrast: 0.75        # flat light: c t at 20 m = 0.71, imagecorruptions' snow blend at level 2 (0.7)
      flake_density: 2000.0 # flakes per megapixel, shared equally by the layers (~930 on 1241x376, ~230 on 610x185)
      flake_diameter_mm: 3.0  # a small aggregate (Locatelli & Hobbs 1974: aggregates of a few mm)
      aperture_mm: 2.0      # entrance pupil: KITTI's 4 mm lens at an assumed f/2; defocuses the near flakes
      flake_alpha: 0.9      # an in-focus flake is nearly opaque
      flake_brightness: 0.95  # white flakes, lit by the overcast sky
      fall_speed_m_s: 1.0   # aggregates fall at ~1 m/s (Locatelli & Hobbs 1974)
      exposure_ms: 2.0      # KITTI's maximum shutter time (Geiger et al. 2013): short trails
      angle_deg: 15.0       # wind drift: fall within +-15 deg of vertical, one angle per sequence
      layer_distances_m: [0.5, 1.0, 2.0, 4.0]  # flake layers; hidden where the scene is nearer
      fallback_camera_height_m: 1.65
      fallback_max_distance_m: 80.0
    strong:
      visibility_m: 300.0   # heavy snow (FMH-1: <= 1/4 mi = 400 m); beta = 1e-2 /m (t = 0.61 at 50 m)
      sensor_noise: true    # re-add the frame's own noise level after the optics (docs/corruptions.md, sensor noise)
      airlight: [0.82, 0.92]  # denser snowfall scatters more: a brighter veil
      contrast: 0.67        # c t at 20 m = 0.55, imagecorruptions' snow blend at level 5 (0.55)
      flake_density: 6000.0 # 3x weak, as rain's streaks
      flake_diameter_mm: 6.0  # large wet aggregates of heavy snow
      aperture_mm: 2.0
      flake_alpha: 0.9
      flake_brightness: 0.95
      fall_speed_m_s: 1.0
      exposure_ms: 2.0
      angle_deg: 30.0       # gusty wind of a snowstorm
      layer_distances_m: [0.5, 1.0, 2.0, 4.0]
      fallback_camera_height_m: 1.65
      fallback_max_distance_m: 80.0


# ---------------------------------------------------------------- stereo depth (issue: stereo rig)
stereo:                     # OpenCV StereoSGBM on image_2 / image_3 (reliocc.stereo.settings; reasons: docs/stereo.md)
  mode: sgbm_3way           # 3 paths: ~15 ms per 610x185 pair on one thread; hh4 is 3 % more accurate at 1.7x the time
  min_disparity: 0          # rectified parallel cameras see every point at a disparity >= 0
  num_disparities: 64       # 0..63 px reach f*B/63 = 3.0 m at 610x185 (f*B = 190 px m); nearer surfaces are < 1 % of hits
  block_size: 5             # 3 has more outliers (0.15 vs 0.09), 7 fewer pixels within 5 %
  p1: 300                   # 12 * block^2: penalty of a 1 px disparity change between neighbours
  p2: 1200                  # 48 * block^2, larger changes: 1.5x OpenCV's usual rule (200/800 gets fewer pixels within 5 %)
  disp12_max_diff: 1        # left-right check at 1 px, the tightest (off: +2.3 points of outliers)
  pre_filter_cap: 31        # clip of the x-derivative prefilter; 15..63 within 0.7 points
  uniqueness_ratio: 10      # percent the best cost must beat the others by; 5 adds outliers, 15 loses 3.6 points of coverage
  speckle_window_size: 100  # regions smaller than this (px) are invalid, never guessed
  speckle_range: 2          # px disparity step that separates two speckle regions
  min_depth_m: 3.1          # nearest depth reported (the search range reaches 3.0 m)
  max_depth_m: 60.0         # farthest depth reported: the grid's far corner is 57.2 m from camera 2

# ---------------------------------------------------------------- models (issue: models)
models:
  # The camera occupancy network (docs/models.md): 2D encoder shared over frames -> voxel
  # lifting (voxel centres projected into each frame) -> bird's-eye-view head with height ->
  # voxel features v (feature_dim) -> linear completion head z = W v + b over the 20 classes.
  # Sized so one online model trains in ~80 s on 2 CPU cores on the default profile.
  architecture:
    encoder_channels: [8, 8, 16]   # 2D stages at strides 2, 4, 8, (16); a few channels suffice for rendered images
    image_features: 8       # channels of the stride-4 map sampled per voxel (sampling cost grows with it)
    fusion: surface           # pool over frames: mean weighted by closeness to each frame's stereo surface, and max
    min_depth_m: 0.5          # metres: a voxel centre closer than this to a camera is not seen by it
    voxel_channels: 4        # per-voxel channels after the lifting MLP (x Z heights = BEV input)
    bev_channels: 8          # channels of the 2D bird's-eye-view network (full, 1/2, 1/4 resolution)
    bev_blocks: 1             # residual 3x3 blocks at 1/2 BEV resolution (dilations 1, 2): ~20 m context
    column_channels: 4       # per-height channels the BEV network returns (x Z heights)
    feature_dim: 8           # learned channels of v (v = these + the 20 prior channels; the head, sigma, calibrators read v)
    norm_groups: 4            # GroupNorm groups: independent of batch size and of the DDP split
    location_prior: true      # v also holds the train split's per-voxel class log-frequencies; the net starts from the prior
    history_grad: false       # false: previous frames are encoded without gradient (5x cheaper lifting backward)
    geometry: true            # lift the stereo depth of all frames (signed distances, free/surface/hidden, point density)
  # Online models: name -> method and its settings (reliocc/models/config.py). Loss weights are the
  # paper's; the rest are documented choices (docs/models.md).
  online:
    baseline: {method: baseline}                                      # L_occ only
    reliocc: {method: reliocc, alpha: 4.0, beta: 6.0, sigma_hidden: 8}   # L_occ + 4 L_au + 6 L_ru (paper)
    reliocc_abs: {method: reliocc, alpha: 4.0, beta: 0.0, sigma_hidden: 8}  # ablation: absolute only
    reliocc_rel: {method: reliocc, alpha: 0.0, beta: 6.0, sigma_hidden: 8}  # ablation: relative only
    hau: {method: hau, weight: 1.0, samples: 2}     # Kendall's T-sample logit-noise loss, weight 1
    dul: {method: dul, weight: 1.0, kl_weight: 0.01}   # feature noise + KL; 0.01 as in DUL
    mcd: {method: mcd, dropout: 0.2, test_samples: 4}  # dropout on BEV output and v; K = 40 test passes (paper)
    lidar: {method: lidar, voxel_channels: 4, bev_channels: 8, bev_blocks: 1, column_channels: 4, feature_dim: 8, norm_groups: 4, location_prior: true}  # LiDAR reference (Table 1): the scan's occupancy through the camera net's BEV trunk sizes; evaluate.lidar
  offline:                  # offline calibrators of the frozen baseline (docs/calibration.md), fitted on calib only
    temps:
      init_temperature: 1.0     # T before fitting: the uncalibrated softmax (Calib3D's TempS start)
    diris:
      odir_lambda: 0.01         # off-diagonal W^2 penalty, / C(C-1): tiny next to the NLL (~0.1-1 nats) on 1e5-1e6 voxels, keeps rare-class rows near the identity
      odir_mu: 0.01             # bias b^2 penalty, / C: same reason
    metac:
      miscoverage: 0.05         # fraction of correctly classified voxels sent to the uniform (Meta-Cal's alpha)
      threshold_samples: 10000  # correct voxels that set the entropy threshold (Meta-Cal caps at 500 on CIFAR; the default calib split has 3e5 voxels)
      init_temperature: 1.0     # T before fitting
    depts:
      threshold: 0.3            # eta, entropy in nats splitting T1 / T2 (Calib3D's --threshold default; max entropy is ln 20 = 3.0)
      init_t1: 1.0              # T1 (entropy > eta) before fitting: Calib3D's start, above T2 as the paper says
      init_t2: 0.9              # T2 (entropy <= eta) before fitting: Calib3D's start
      init_k1: 0.0              # alpha = k1 d + k2 (d in m, k1 in 1/m) starts at 1 at every depth; Calib3D's 0.1 d + 0 is 0 at the sensor
      init_k2: 1.0
    reliocc_cal:                # ReliOcc uncertainty-aware calibration; also used by reliocc_cal_scale / _abs / _rel
      hidden: 16                # sigma MLP D -> 16 -> 1, as the online sigma head; its apply cost grows with it (~N D hidden)
      init_sigma: 1.0           # sigma of every voxel before fitting (output layer starts at 0)
      init_k1: 0.0              # T_sigma = k1 sigma + k2 starts at 1: the unfitted calibrator is softmax(z)
      init_k2: 1.0
      affine: true              # learn the diagonal W and bias b (paper); false fixes them, keeping the argmax
      weight_au: 1.5            # weight of L_au (paper)
      weight_ru: 1.0            # weight of L_ru (paper)
      weight_calib: 4.0         # weight of the calibration NLL (paper)

train:
  seeds: [0]                # training seeds: every online model is trained, calibrated and evaluated once per seed (a DVC matrix axis; configs/seeds.yaml: 5)
  extra_seeds: {models: [], seeds: []}  # more training seeds for some online models (stage train-extra@<model>-<seed>): none in tiny (CI's seed check adds train.seeds instead)
  epochs: 1                 # one pass over the tiny train split (6 scans, 3 steps)
  lr: 0.004                 # AdamW peak learning rate (paper: 2e-4 for ResNet-50 nets over 20-40 epochs; ours is tiny and short)
  final_lr_ratio: 0.05      # cosine decay from lr to lr * this over all steps
  weight_decay: 0.0001      # AdamW decoupled weight decay
  batch_size: 2             # samples per step and per rank (DDP: effective batch = this x ranks)
  grad_clip: 5.0            # max global gradient norm (0 = off); guards the first steps of the scal losses
  workers: 0                # DataLoader worker processes (results do not depend on it)
  threads: 2                # torch.set_num_threads: the 2 cores of the reference machine
  cache_samples: true       # keep decoded samples in memory after their first load (default split: ~130 MB)
  occupancy_loss: {ce: 1.0, geo_scal: 0.5, sem_scal: 0.1}  # L_occ term weights (MonoScene: 1, 1, 1; see docs/models.md)
  val_every: 1              # val IoU / mIoU / ECE_sem after every epoch, for the training curves (0 = never; never used to select)

calibrate:                  # fitting of every offline calibrator (network frozen, calib split only, never val)
  fit:                      # how each method is fitted (reliocc.calibration.config.FitSettings)
    seed: 0                 # seed of the generator of shuffles, random pairs, noise, MetaC's held-out voxels
    steps: 200              # AdamW steps (tiny: a smoke test, not converged)
    lr: 0.001               # AdamW learning rate (paper: 1e-3)
    weight_decay: 0.0       # decay would pull DiriS's W and ReliOcc's diagonal W to 0, not to the identity
    batch_size: 512         # voxels per step
    log_every: 20           # steps per row of the fitting curve (reports/calibration/seed<S>/<method>.csv; 'epoch' there = passes so far, fractional)
  scans_per_batch: 2        # scans per forward of the frozen network when collecting the calib outputs
  workers: 0                # DataLoader workers for that pass (results do not depend on it)
  threads: 2                # torch CPU threads of the frozen network's pass over the calib split
  fit_threads: 1            # torch CPU threads while fitting: ~1e3-voxel batches run fastest on one, immune to oversubscribed cores
  resamples: 3              # every calibrator also fitted on 3 bootstrap resamples of the calib streets (same frozen pass): the report's spread of its ECE/PRR
  resample_street_frames: 0 # streets resampled: 0 = a sequence each (the synthetic world); > 0 = blocks of this many frames (one long real sequence)

# ---------------------------------------------------------------- evaluation and report (issue: pipeline)
evaluate:
  # Tiny runs one of each kind of stage, not the full matrix (CI time; params.yaml runs it all):
  # the baseline, ReliOcc (sigma head) and MC dropout (K passes); three offline calibrators (a
  # temperature, MetaC's rejection, ReliOcc's uncertainty-aware one); clean and the strong level
  # of each corruption. 19 stages instead of 31.
  models: [baseline, reliocc, mcd]
  # LiDAR reference models (models.online, method lidar: the scan's voxelised occupancy), trained like the camera
  # models (stage train_lidar@<model>-<seed>) and evaluated on clean only: the paper's Table 1, camera vs LiDAR.
  lidar: [lidar]
  # Trivial reference predictors, evaluated on clean data only.
  references: [empty, prior]
  # The frozen network the offline calibrators are fitted on (one of the models above).
  calibration_base: baseline
  # Offline calibrators fitted on the calib split on top of that frozen network (calibrate@ stages).
  calibrators: [temps, metac, metac_keep, reliocc_cal]
  # Condition name -> its corruption and severity, a level of the corruptions section. Each condition is its own
  # stage (condition@<name>, evaluate@<name>) depending on that level (corruptions.<corruption>.<severity>) and on
  # that corruption's module alone (corruptions/<corruption>.py): changing one level or one corruption's code
  # re-runs only its conditions. A new condition: `dvc exp run -S '+evaluate.conditions.snow-strong={corruption: snow, severity: strong}'`.
  conditions:
    clean: {corruption: clean, severity: none}
    frame_drop-strong: {corruption: frame_drop, severity: strong}
    sunlight-strong: {corruption: sunlight, severity: strong}
    fog-strong: {corruption: fog, severity: strong}
    rain-strong: {corruption: rain, severity: strong}
  batch_size: 2              # scans per forward pass
  workers: 0                # DataLoader worker processes (results do not depend on it)
  threads: 2                # torch CPU threads of an evaluation
  metrics:
    ece_bins: 15            # the paper's M = 15 equal-width bins
    prr_bins: 10000         # confidence histogram for PRR: within 1e-4 of the exact sort
  states:                   # every scan's tallies (artifacts/states/<condition>/<model>.npz), for the bootstrap intervals
    prr_bins: 1000          # their PRR histogram, the fine one coarsened: PRR moves by < 1e-3, a file is ~13 kB per scan
    street_frames: 0        # 0: a sequence is one street (the synthetic world); > 0 splits a long real sequence into streets of this many frames
  save_samples: 2           # val samples per (model, condition) kept for the error/uncertainty figures
  external:                 # a foreign stereo-voxel model (it imports nothing of ours), run as the field's codebases are
    - name: foreign
      command: python examples/foreign_model/run.py --dataset {dataset} --predictions {predictions} --sequences {sequences} --grid {grid} --first-label 7  # the val labels start at data.synthetic.first_label.val
      deps: examples/foreign_model

report:
  figure_dpi: 80              # PNG resolution (dots per inch); tiny: small files, quick to draw
  map_samples: 1              # val samples drawn in the error/uncertainty top-view figure (rows); tiny: one
  map_condition: clean        # condition of the error/uncertainty maps (the paper's Figure 3 is on clean val)
  intervals:                  # every number's 95 % interval: the street jackknife t (docs/statistics.md; coverage: benchmarks/bench_coverage.py)
    level: 0.95               # confidence level of every interval; Holm adjusts the families at 1 - level
  families:                   # declared before the numbers (docs/statistics.md): primary = clean ReliOcc vs baseline, its 6 claim columns
    secondary: [claim, robustness]  # tests at every corrupted condition, Holm-adjusted together: the claim re-tested there, the difference of drops
  non_inferiority:            # accuracy margins of the claim ("accuracy held"), on the paper's scale (its Table 2: ReliOcc vs baseline)
    iou: {margin: 0.007, scale: absolute}   # -0.7 pp: the paper's own VoxFormer row loses 0.68 pp IoU (SGN gains 0.33)
    miou: {margin: 0.05, scale: relative}   # -5 % of the baseline's mIoU: 0.66 pp of VoxFormer's 13.17 %; the paper's rows move +0.26 / +0.13 pp
  attribution:                # drops attributed by ablation: <condition>@clean-stereo and <condition>@clean-images evaluations (stage attribution@<condition>)
    models: [baseline, reliocc]  # evaluated on both variants of each condition, every training seed of theirs
    conditions: [fog-strong]  # tiny: one, to exercise the stage
