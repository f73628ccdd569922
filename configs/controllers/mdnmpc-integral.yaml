# Tuned gains of the mdnmpc-integral baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller mdnmpc-integral --workers 2
# on tunnels straight, sloped, curved, seeds 1000…1001 (disjoint from the evaluation's
# seeds 0…), commit 2e136743b4b0a87988749adebe7813f02a7c2605-dirty, 2.8 min. Winner: 6 of 6 flights successful,
# mean tracking RMSE 0.0457 m. fly --controller mdnmpc-integral merges these under its own params.
params:
  integrator:
    gain_1_s3: [9.0, 9.0, 18.0]
