# Parameters of the replay node (hipcal-replay --ros-args --params-file FILE).
# Written by `hipcal params replay` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Plays a bag or the simulator onto the raw topics (see the module docstring).
replay:
  ros__parameters:
    # Bag directory or .mcap file to play; empty: the simulator [str]
    bag: ''
    # Playback rate: a factor of real time (e.g. 100), or 'afap' for as fast as the flow-controlled
    # consumers take it [str]
    rate: afap
    # Start this far into the bag, s [float; 0..]
    start_offset: 0.0
    # Play this much data time, s (0: all) [float; 0..]
    playback_duration: 0.0
    # Stop at this data time, UTC POSIX s (0: no limit) [float]
    playback_until: 0.0
    # Start again at the end [bool]
    loop: false
    # Topics to play (empty: all) [str[]]
    topics: ['']
    # Play topics matching this regular expression [str]
    regex: ''
    # Do not play topics matching this regular expression (default: diagnostics, flow control and
    # replay status of the recorded run) [str]
    exclude_regex: ^/diagnostics$|^/rosout$|^/parameter_events$|^/hipcal/flow/|^/replay/
    # Publish /clock at this wall rate, Hz (0: no) [float; 0..]
    clock: 0.0
    # Start paused [bool]
    start_paused: false
    # Wait this long before playing, s [float; 0..]
    delay: 0.0
    # Messages a flow-controlled consumer may have outstanding per topic [int; 1..100000]
    window: 512
    # Fully qualified names of flow-controlled consumers to wait for before playing [str[]]
    expect_consumers: ['']
    # Stop (exit 1) if an expect_consumers node has not announced itself after, s [float; 0..]
    consumer_timeout: 60.0
    # Simulator source: days to simulate [float; 0..]
    sim_days: 1.0
    # Simulator source: seed [int]
    sim_seed: 1
    # Simulator source: start date (empty: scenario's) [str]
    sim_start: ''
    # Simulator source: scenario file [str]
    sim_scenario: ''
    # Simulator source: where to write the truth [str]
    sim_truth_dir: ''
    # Exit when playback ends [bool]
    exit_when_done: true
    # Wall-clock period of this node's /diagnostics status, s [float; 0.05..60; read-only]
    diagnostics_period_s: 1.0
