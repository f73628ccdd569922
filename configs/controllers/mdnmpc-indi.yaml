# Tuned gains of DAPCF's MDNMPC, shared by every MDNMPC controller (docs/mdnmpc.md). Produced by:
#   python -m dapcf.experiments.tune --controller mdnmpc-indi --workers 2
# on tunnels straight, sloped, curved, seeds 1000…1001 (disjoint from the evaluation's
# seeds 0…), commit 2e136743b4b0a87988749adebe7813f02a7c2605, 2.5 min. Winner: 6 of 6 flights successful,
# mean tracking RMSE 0.0115 m. fly --controller mdnmpc-indi merges these under its own params.
params:
  mpc:
    mpc: {q_cross_track: 2700.0}
