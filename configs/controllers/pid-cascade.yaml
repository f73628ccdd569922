# Tuned gains of the pid-cascade baseline (docs/baselines.md, "Baselines"). Produced by:
#   python -m dapcf.experiments.tune --controller pid-cascade --tunnels straight,sloped,curved --seed 1000 --seeds 1 --passes 1 --scales 0.5,1.5,2,3 --workers 1
# on tunnels straight, sloped, curved, seeds 1000…1000 (disjoint from the evaluation's
# seeds 0…), commit e60928c99e6a2420f410a1fa4c94e4dc140ed3a9-dirty, 9.8 min. Winner: 3 of 3 flights successful,
# mean tracking RMSE 0.0241 m. fly --controller pid-cascade merges these under its own params.
params:
  pid:
    attitude_p_1_s: [8.0, 8.0, 4.0]
    position_p_1_s: [2.8499999999999996, 2.8499999999999996, 3.0]
    rate_d: [0.003, 0.003, 0.0]
    rate_i: [0.75, 0.75, 0.30000000000000004]
    rate_p: [0.24, 0.24, 0.6000000000000001]
    velocity_d: [0.6000000000000001, 0.6000000000000001, 0.0]
    velocity_i_1_s2: [1.2000000000000002, 1.2000000000000002, 6.0]
    velocity_p_1_s: [5.4, 5.4, 12.0]
