# Consecutive telemetry formats as time-tagged by the ground stations.
# All arrays have equal length; header.stamp = UTC of the first format on the replay clock.
std_msgs/Header header
uint64[] format_counter     # telemetry format number (one format = 2 457 600 OBT ticks = 10.6667 s)
uint64[] obt_ticks          # OBT at the start of the format, ticks of 1/230400 s nominal
float64[] gst_utc_s         # ground-station time tag, UTC POSIX s; light time and delays NOT removed
float64[] reported_delay_s  # receiver delay the station reported for this tag, s
string[] station            # station code (ODW, PER, KRU, GDS, or any code in the station table)
