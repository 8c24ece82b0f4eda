# Parameters of the recorder node (hipcal-recorder --ros-args --params-file FILE).
recorder:
  ros__parameters:
    output: out/recording       # bag directory (or .mcap file) to write
    topics: [/diagnostics]      # topics to record
    regex: "^/hipcal/(?!flow/)" # and topics matching this
    exclude_regex: ""
    all: false                  # every topic discovered
    compression: zstd           # zstd | lz4 | none
    max_bag_size: 0             # split at this size, bytes (0: no)
    max_bag_duration: 0.0       # split at this data duration, s (0: no)
    max_chunk_age: 2.0          # a SIGKILL loses at most this much, s
