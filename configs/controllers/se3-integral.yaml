# Tuned gains of the se3-integral baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller se3-integral --tunnels straight,sloped,curved --seed 1000 --seeds 1 --passes 1 --scales 0.5,1.5,2,3 --workers 1
# on tunnels straight, sloped, curved, seeds 1000…1000 (disjoint from the evaluation's
# seeds 0…), commit e60928c99e6a2420f410a1fa4c94e4dc140ed3a9-dirty, 4.6 min. Winner: 3 of 3 flights successful,
# mean tracking RMSE 0.0234 m. fly --controller se3-integral merges these under its own params.
params:
  integrator:
    gain_1_s3: [3.0, 3.0, 6.0]
  se3:
    attitude_gain_1_s: [8.0, 8.0, 3.0]
    pass_through_rate_gain_1_s: 20.0
    position_gain_1_s2: [18.0, 18.0, 30.0]
    velocity_gain_1_s: [12.0, 12.0, 18.0]
