# The baseline of the paper's comparison: MDNMPC without INDI at a fixed speed, straight tunnel.
#   python -m dapcf.fly --mission configs/missions/straight-fixed-baseline.yaml --json
tunnel: straight
vehicle: dapcf-250
controller: mdnmpc
solver: rti
speed_policy: fixed
v_fixed_m_s: 0.6          # FlightParams.fixed_speed_m_s default (docs/parameters.md)
seed: 0
