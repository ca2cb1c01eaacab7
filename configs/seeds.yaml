# The seeds profile (an overlay of params.yaml: only the keys it changes; `make repro PROFILE=configs/seeds.yaml`):
# baseline and ReliOcc trained with 5 seeds each on the default world, calibrated with TempS and ReliOcc's offline
# calibrator, every condition evaluated, the report giving the mean and spread over seeds beside the bootstrap intervals.
train:
  seeds: [0, 1, 2, 3, 4]
  extra_seeds: {models: [], seeds: []}  # every model has the five seeds above
evaluate:
  models: [baseline, reliocc]
  calibrators: [temps, reliocc_cal]
