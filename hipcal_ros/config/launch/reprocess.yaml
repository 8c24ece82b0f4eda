# Reprocess a bag as fast as the pipeline takes it (what `hipcal reprocess` starts), by hand:
#   hipcal launch hipcal_ros/config/launch/reprocess.yaml
# The recorder starts first and announces itself; replay waits for it (expect_consumers) and
# ends once every flow-controlled consumer has processed everything. Stop with Ctrl-C: the
# recorder finalises its bag. Calibration nodes join this list as they land (each one's name
# goes into expect_consumers).
nodes:
  - node: recorder
    parameters:
      - {output: out/launch_reprocess, regex: "^/hipcal/(?!flow/)", topics: [/diagnostics]}
  - node: replay
    parameters:
      - {bag: bags/sample/raw, rate: afap, expect_consumers: [/recorder], exit_when_done: true}
