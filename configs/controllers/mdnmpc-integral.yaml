# Tuned gains of the mdnmpc-integral baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller mdnmpc-integral --tunnels straight,sloped,curved --seed 1000 --seeds 1 --passes 1 --scales 0.5,2,3 --workers 1
# on tunnels straight, sloped, curved, seeds 1000…1000 (disjoint from the evaluation's
# seeds 0…), commit e60928c99e6a2420f410a1fa4c94e4dc140ed3a9-dirty, 2.7 min. Winner: 1 of 3 flights successful,
# mean tracking RMSE 0.0379 m. fly --controller mdnmpc-integral merges these under its own params.
params:
  integrator:
    gain_1_s3: [3.0, 3.0, 6.0]
