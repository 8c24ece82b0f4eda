# Reprocess a bag as fast as the pipeline takes it (what `hipcal reprocess` starts), by hand:
#   HIPCAL_BAG=bags/sample/raw HIPCAL_OUT=out/run1 hipcal launch hipcal_ros/config/launch/reprocess.yaml
# (defaults: the sample bag into out/launch_reprocess, which must not hold a bag yet).
# The recorder starts first; every producer waits for its consumers (expect_consumers),
# the recorder exits once every flow topic has ended. Stop with Ctrl-C: the recorder
# finalises its bag.
# Written by `hipcal params --write` from the calibrations' registry (reprocess.plan);
# do not edit: a test keeps it equal to what would be written.
# ros2 launch YAML format (launch_ros): the same file runs under `ros2 launch`.
launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-recorder
      name: recorder
      param:
        - {name: topic_prefix, value: ''}
        - {name: output, value: $(env HIPCAL_OUT out/launch_reprocess)}
        - {name: topics, value: [/diagnostics, /hipcal/clock/solution, /hipcal/clock/station_delays, /hipcal/gyro/calibration, /hipcal/gyro/destorage, /hipcal/gyro/rates, /hipcal/orbit/events, /hipcal/thruster/calibration, /hipcal/thruster/firings, /hipcal/time/corrected, /hipcal/time/station_delays, /hipcal/time/tagged, /hipcal/torque/calibration]}
        - {name: regex, value: '^/hipcal/(?!flow/)'}
        - {name: flow_topics, value: [/hipcal/clock/solution, /hipcal/clock/station_delays, /hipcal/gyro/calibration, /hipcal/gyro/destorage, /hipcal/gyro/rates, /hipcal/orbit/events, /hipcal/thruster/calibration, /hipcal/thruster/firings, /hipcal/time/corrected, /hipcal/time/station_delays, /hipcal/time/tagged, /hipcal/torque/calibration]}
        - {name: expect_producers, value: [/replay, /clock, /gyro, /orbit, /thruster, /timetag, /torque]}
        - {name: exit_when_inputs_end, value: true}
        - {name: message_info, value: true}
  - node:
      pkg: hipcal_ros
      exec: hipcal-clock
      name: clock
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: expect_consumers, value: [/torque, /recorder]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-gyro
      name: gyro
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: expect_consumers, value: [/thruster, /torque, /recorder]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-orbit
      name: orbit
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: expect_consumers, value: [/clock, /gyro, /thruster, /torque, /recorder]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-thruster
      name: thruster
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: expect_consumers, value: [/torque, /recorder]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-timetag
      name: timetag
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: expect_consumers, value: [/clock, /orbit, /recorder]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-torque
      name: torque
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: expect_consumers, value: [/recorder]}
  - node:
      pkg: hipcal_ros
      exec: hipcal-replay
      name: replay
      param:
        - {name: consumer_timeout, value: 600.0}
        - {name: bag, value: $(env HIPCAL_BAG bags/sample/raw)}
        - {name: expect_consumers, value: [/clock, /gyro, /orbit, /thruster, /timetag, /torque]}
        - {name: exit_when_done, value: true}
        - {name: loop, value: false}
        - {name: rate, value: afap}
