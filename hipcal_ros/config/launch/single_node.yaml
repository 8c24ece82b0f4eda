# One node alone, with a params file and inline overrides (same as
#   hipcal-replay --ros-args --params-file hipcal_ros/config/replay.yaml -p rate:=10.0):
#   hipcal launch hipcal_ros/config/launch/single_node.yaml
nodes:
  - node: replay
    name: replay
    parameters:
      - ../replay.yaml
      - {rate: 10.0}
