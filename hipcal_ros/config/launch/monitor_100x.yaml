# Live-style monitoring: replay the simulator's telemetry at 100x real time with /clock, and
# record what arrives (a monitor node joins here when it lands).
#   hipcal launch hipcal_ros/config/launch/monitor_100x.yaml
# ros2 launch YAML format (launch_ros): the same file runs under `ros2 launch`.
launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-replay
      name: replay
      param:
        - {name: rate, value: 100.0}
        - {name: clock, value: 10.0}
        - {name: sim_days, value: 1.0}
        - {name: sim_seed, value: 1}
        - {name: exit_when_done, value: false}
  - node:
      pkg: hipcal_ros
      exec: hipcal-recorder
      name: recorder
      param:
        - {name: output, value: out/monitor_100x}
        - {name: regex, value: "^/hipparcos/"}
        - {name: topics, value: [/diagnostics]}
