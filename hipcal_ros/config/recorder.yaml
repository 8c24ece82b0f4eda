# Parameters of the recorder node (hipcal-recorder --ros-args --params-file FILE).
# Written by `hipcal params recorder` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# recorder: topics (by list, regex, or all discovered) into a rosbag2 MCAP bag.
recorder:
  ros__parameters:
    # Take source/receive times from rclpy's message info (needs the single-threaded executor);
    # false: receive time = callback time, for composing with nodes on the EventsExecutor
    # [bool; read-only]
    message_info: true
    # Bag directory (or .mcap file) to write [str; read-only]
    output: ''
    # Topics to record [str[]]
    topics: ['']
    # Record topics matching this regular expression [str]
    regex: ''
    # Do not record topics matching this [str]
    exclude_regex: ''
    # Record every topic discovered [bool]
    all: false
    # Topics recorded as a flow-controlled consumer (their publishers wait for the recorder; the run
    # can end on their FlowEnd) [str[]]
    flow_topics:
      - /hipcal/clock/solution
      - /hipcal/clock/station_delays
      - /hipcal/gyro/calibration
      - /hipcal/gyro/destorage
      - /hipcal/gyro/rates
      - /hipcal/orbit/events
      - /hipcal/thruster/calibration
      - /hipcal/thruster/firings
      - /hipcal/time/corrected
      - /hipcal/time/station_delays
      - /hipcal/time/tagged
      - /hipcal/torque/calibration
      - /hipparcos/att/reconstructed
      - /hipparcos/ops/events
      - /hipparcos/orbit/ephemeris
      - /hipparcos/tm/gyro
      - /hipparcos/tm/thrusters
      - /hipparcos/tm/time_tags
    # Fully qualified names of flow-controlled producers whose end of stream must have come before
    # the inputs count as ended [str[]]
    expect_producers: ['']
    # Finish the bag and exit once every listed flow-controlled topic has ended (FlowEnd received,
    # every message recorded) [bool]
    exit_when_inputs_end: false
    # Chunk compression (one of: zstd, lz4, none) [str]
    compression: zstd
    # Split at this file size, bytes (0: no) [int; 0..]
    max_bag_size: 0
    # Split at this data duration, s (0: no) [float; 0..]
    max_bag_duration: 0.0
    # Namespace of an isolated run's topics (hipcal reprocess sharing a domain): written into the
    # bag without it [str; read-only]
    topic_prefix: ''
    # Close the chunk being built and hand it to the OS once its first message is this old, s of
    # wall time, checked on every message and on a timer (a SIGKILL loses at most this much; 0:
    # every message) [float; 0..]
    max_chunk_age: 2.0
    # Wall-clock period of this node's /diagnostics status, s [float; 0.05..60; read-only]
    diagnostics_period_s: 1.0
