# Thruster firings as recorded. All arrays have equal length.
uint8 PLUS_X = 0
uint8 MINUS_X = 1
uint8 PLUS_Y = 2
uint8 MINUS_Y = 3
uint8 PLUS_Z = 4
uint8 MINUS_Z = 5
float64 UNIT_S = 0.013333333333333334  # one on-time unit, s (1/75 s)
std_msgs/Header header
uint64[] obt_ticks          # OBT at the start of the observational frame in which the firing began, ticks
uint8[] thruster            # thruster index: 0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z
uint16[] on_time_units      # recorded on-time, units of 1/75 s (0 = zero-length firing)
