# Tuned gains of the se3-tuned baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller se3-tuned --tunnels straight,sloped,curved --seed 1000 --seeds 1 --passes 1 --scales 0.5,1.5,2,3 --workers 1
# on tunnels straight, sloped, curved, seeds 1000…1000 (disjoint from the evaluation's
# seeds 0…), commit 59d7fa6ed20754f6f16e404953b73bd304d47fbe-dirty, 4.2 min. Winner: 3 of 3 flights successful,
# mean tracking RMSE 0.0300 m. fly --controller se3-tuned merges these under its own params.
params:
  se3:
    attitude_gain_1_s: [8.0, 8.0, 3.0]
    pass_through_rate_gain_1_s: 20.0
    position_gain_1_s2: [18.0, 18.0, 30.0]
    velocity_gain_1_s: [12.0, 12.0, 18.0]
