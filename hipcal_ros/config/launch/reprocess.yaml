# Reprocess a bag as fast as the pipeline takes it (what `hipcal reprocess` starts), by hand:
#   hipcal launch hipcal_ros/config/launch/reprocess.yaml
# The recorder starts first and announces itself; replay waits for it (expect_consumers) and
# ends once every flow-controlled consumer has processed everything. Stop with Ctrl-C: the
# recorder finalises its bag. Calibration nodes join this list as they land (each one's name
# goes into expect_consumers).
# ros2 launch YAML format (launch_ros): the same file runs under `ros2 launch`.
launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-recorder
      name: recorder
      param:
        - {name: output, value: out/launch_reprocess}
        - {name: regex, value: "^/hipcal/(?!flow/)"}
        - {name: topics, value: [/diagnostics]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-replay
      name: replay
      param:
        - {name: bag, value: bags/sample/raw}
        - {name: rate, value: afap}
        - {name: expect_consumers, value: [/recorder]}
        - {name: exit_when_done, value: true}
