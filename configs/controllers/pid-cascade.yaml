# Tuned gains of the pid-cascade baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller pid-cascade --workers 2
# on tunnels straight, sloped, curved, seeds 1000…1001 (disjoint from the evaluation's
# seeds 0…), commit 2e136743b4b0a87988749adebe7813f02a7c2605-dirty, 8.0 min. Winner: 6 of 6 flights successful,
# mean tracking RMSE 0.0138 m. fly --controller pid-cascade merges these under its own params.
params:
  pid:
    attitude_p_1_s: [12.0, 12.0, 6.0]
    position_p_1_s: [8.549999999999999, 8.549999999999999, 9.0]
    rate_d: [0.003, 0.003, 0.0]
    rate_i: [0.75, 0.75, 0.30000000000000004]
    rate_p: [0.24, 0.24, 0.6000000000000001]
    velocity_d: [0.6000000000000001, 0.6000000000000001, 0.0]
    velocity_i_1_s2: [0.6000000000000001, 0.6000000000000001, 3.0]
    velocity_p_1_s: [5.4, 5.4, 12.0]
