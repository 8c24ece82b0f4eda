# Live-style monitoring: replay the simulator's telemetry at 100x real time with /clock, and
# record what arrives (a monitor node joins here when it lands).
#   hipcal launch hipcal_ros/config/launch/monitor_100x.yaml
nodes:
  - node: replay
    parameters:
      - {rate: 100.0, clock: 10.0, sim_days: 1.0, sim_seed: 1, exit_when_done: false}
  - node: recorder
    parameters:
      - output: out/monitor_100x
        regex: "^/hipparcos/"
        topics: [/diagnostics]
