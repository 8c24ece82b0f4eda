# Parameters of the replay node (hipcal-replay --ros-args --params-file FILE); every one the
# node declares, with its meaning (`hipcal-replay --help` lists them too).
replay:
  ros__parameters:
    bag: bags/sample/raw        # bag directory or .mcap; empty: the built-in simulator
    rate: afap                  # a factor of real time, or afap (as fast as consumers take it)
    start_offset: 0.0           # s into the bag
    playback_duration: 0.0      # s of data (0: all)
    playback_until: 0.0         # UTC POSIX s (0: no limit)
    loop: false                 # start again at the end
    topics: [""]                # empty: all
    regex: ""                   # play topics matching this
    exclude_regex: "^/diagnostics$|^/rosout$|^/parameter_events$|^/hipcal/flow/|^/replay/"
    clock: 0.0                  # Hz of /clock (0: none)
    start_paused: false
    delay: 0.0                  # s before playing
    window: 512                 # messages a flow-controlled consumer may have outstanding
    expect_consumers: [""]      # fully qualified node names to wait for
    consumer_timeout: 60.0      # stop (exit 1) if one has not announced itself by then, s
    sim_days: 1.0               # simulator source (bag empty): days to simulate
    sim_seed: 1                 # simulator source: seed
    sim_start: ""               # simulator source: start date (empty: the scenario's)
    sim_scenario: ""            # simulator source: scenario file merged over the default
    sim_truth_dir: ""           # simulator source: where its truth goes (empty: a temp dir)
    exit_when_done: true        # exit once playback has ended and been taken
    diagnostics_period_s: 1.0   # wall-clock period of /diagnostics, s
