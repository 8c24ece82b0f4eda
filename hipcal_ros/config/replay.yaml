# Parameters of the replay node (hipcal-replay --ros-args --params-file FILE).
replay:
  ros__parameters:
    bag: bags/sample/raw        # bag directory or .mcap; empty: the built-in simulator
    rate: afap                  # a factor of real time, or afap
    start_offset: 0.0           # s into the bag
    playback_duration: 0.0      # s of data (0: all)
    playback_until: 0.0         # UTC POSIX s (0: no limit)
    loop: false
    topics: [""]                # empty: all
    regex: ""
    exclude_regex: ""
    clock: 0.0                  # Hz of /clock (0: none)
    start_paused: false
    delay: 0.0                  # s before playing
    window: 512                 # messages a flow-controlled consumer may have outstanding
    expect_consumers: [""]      # fully qualified node names to wait for
    exit_when_done: true
