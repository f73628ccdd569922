# The paper's full DAPCF through the sloped tunnel (the default flight, written out):
#   python -m dapcf.fly --mission configs/missions/sloped-dapcf.yaml
# Every key is optional; command-line options override them (python -m dapcf.fly --help).
tunnel: sloped
vehicle: dapcf-250
controller: mdnmpc-indi   # MDNMPC + dual-loop INDI
solver: rti
speed_policy: adaptive    # v_max from the estimated disturbance
seed: 0
