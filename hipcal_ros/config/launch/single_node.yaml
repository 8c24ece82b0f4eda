# One node alone, with a params file and inline overrides (same as
#   hipcal-replay --ros-args --params-file hipcal_ros/config/replay.yaml -p bag:=bags/sample/raw
#   -p rate:=10.0; replay.yaml holds the defaults, with an empty bag: the built-in simulator):
#   hipcal launch hipcal_ros/config/launch/single_node.yaml
# ros2 launch YAML format (launch_ros): the same file runs under `ros2 launch`.
launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-replay
      name: replay
      param:
        - {from: $(dirname)/../replay.yaml}
        - {name: bag, value: bags/sample/raw}
        - {name: rate, value: 10.0}
