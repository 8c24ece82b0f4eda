# One entry of the operations reports.
string GYRO_DESTORAGE = "gyro_destorage"
string GYRO_ON = "gyro_on"
string GYRO_OFF = "gyro_off"
string GAS_TANK_CHANGE = "gas_tank_change"
string SUN_POINTING_START = "sun_pointing_start"
string SUN_POINTING_END = "sun_pointing_end"
string HEATER_ANOMALY = "heater_anomaly"
std_msgs/Header header
string kind                 # one of the constants above
float64 utc_s               # UTC POSIX s as reported; a gyro_destorage carries only its day (00:00 UTC)
uint8 gyro_id               # the gyro concerned (1..5), else 0
string detail               # free text from the report
