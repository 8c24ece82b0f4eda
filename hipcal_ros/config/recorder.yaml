# Parameters of the recorder node (hipcal-recorder --ros-args --params-file FILE); every one
# the node declares, with its meaning (`hipcal-recorder --help` lists them too).
recorder:
  ros__parameters:
    output: out/recording       # bag directory (or .mcap file) to write
    topics: [/diagnostics]      # topics to record
    regex: "^/hipcal/(?!flow/)" # and topics matching this
    exclude_regex: ""           # but not those matching this
    all: false                  # every topic discovered
    flow_topics:                # recorded as a flow-controlled consumer (publishers wait for it)
      - /hipcal/clock/solution
      - /hipcal/gyro/calibration
      - /hipcal/orbit/events
      - /hipcal/thruster/calibration
      - /hipcal/time/corrected
      - /hipcal/time/station_delays
      - /hipcal/torque/calibration
      - /hipparcos/att/reconstructed
      - /hipparcos/ops/events
      - /hipparcos/orbit/ephemeris
      - /hipparcos/tm/gyro
      - /hipparcos/tm/thrusters
      - /hipparcos/tm/time_tags
    exit_when_inputs_end: false # finish the bag once every listed flow topic has ended
    expect_producers: [""]      # producers whose end of stream must have come first (reprocess names them)
    message_info: true          # source/receive times from message info (single-threaded executor)
    compression: zstd           # zstd | lz4 | none
    max_bag_size: 0             # split at this size, bytes (0: no)
    max_bag_duration: 0.0       # split at this data duration, s (0: no)
    max_chunk_age: 2.0          # a SIGKILL loses at most this much, s
    diagnostics_period_s: 1.0   # wall-clock period of /diagnostics, s
