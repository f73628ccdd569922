# The curved tunnel logged as a ROS 2 bag (docs/ros2.md), turning back instead of landing if a
# passage is refused, with a shorter timeout:
#   python -m dapcf.fly --mission configs/missions/curved-ros2-log.yaml --log curved-bag
tunnel: curved
seed: 3
log_format: ros2
params:
  mission:
    max_duration_s: 40.0        # chosen: the 30 paper-tunnel flights take 5.4-7.2 s (README, Results)
    no_passage_action: return
