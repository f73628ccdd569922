# Tuned gains of the se3-tuned baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller se3-tuned --workers 2
# on tunnels straight, sloped, curved, seeds 1000…1001 (disjoint from the evaluation's
# seeds 0…), commit 2e136743b4b0a87988749adebe7813f02a7c2605, 5.0 min. Winner: 4 of 6 flights successful,
# mean tracking RMSE 0.0360 m. fly --controller se3-tuned merges these under its own params.
params:
  se3:
    attitude_gain_1_s: [8.0, 8.0, 3.0]
    pass_through_rate_gain_1_s: 20.0
    position_gain_1_s2: [36.0, 36.0, 60.0]
    velocity_gain_1_s: [12.0, 12.0, 18.0]
