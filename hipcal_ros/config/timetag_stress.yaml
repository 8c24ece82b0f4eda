# Station table for bags of the stress scenario (scenario_stress.yaml), whose Goldstone tracks
# from the launch on: `hipcal solve BAG --out OUT --params hipcal_ros/config/timetag_stress.yaml`
# (or --params-file for hipcal-timetag). With the default table (Goldstone from 1990-03-15, as
# in the mission) its tags before that date are rejected as station_not_valid.
timetag:
  ros__parameters:
    stations:
      - "ODW 49.712 8.972 400.0 1989-08-08T00:00:00 1993-08-15T00:00:00"    # Odenwald
      - "PER -31.806 115.888 20.0 1989-08-08T00:00:00 1993-08-15T00:00:00"  # Perth
      - "KRU 5.251 -52.805 15.0 1989-08-08T00:00:00 1993-08-15T00:00:00"    # Kourou
      - "GDS 35.342 -116.874 944.0 1989-08-08T00:00:00 1993-08-15T00:00:00" # Goldstone, from the launch
