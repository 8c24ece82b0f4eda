# Readings of one gyro. rate = counts * quantum_rad / integration_s (rad/s).
std_msgs/Header header
uint8 gyro_id               # gyro number, 1..5
float64 quantum_rad         # angle of one count, rad (9e-6 deg on Hipparcos)
float64 integration_s       # time one reading covers, s (two 16/15 s readouts summed = 32/15 s)
uint64[] obt_ticks          # OBT at the start of each reading, ticks
int32[] counts              # counts accumulated over the reading
