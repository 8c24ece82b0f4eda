# Corrected time for one input time-tag block. All arrays have equal length.
# /hipcal/time/tagged: as the timetag node tags it; /hipcal/time/corrected: the clock node's
# re-publication of it with its bridged station delays applied (FLAG_DELAY_BRIDGED).
uint8 FLAG_BELOW_HORIZON = 1
uint8 FLAG_REJECTED_OUTLIER = 2
uint8 FLAG_DELAY_UNCALIBRATED = 4   # no hand-over has tied this station's delay to a reference station yet
uint8 FLAG_DELAY_BRIDGED = 8        # delay bridged by the clock from calibrated passes (bit 2 then clear)
uint8 QUALITY_CUT_SHORT = 1         # published after a stop of the run (signal, replay's ~/stop, a producer
                                    # gone): corrected without the ephemeris or hand-overs beyond the stop, not nominal
std_msgs/Header header
uint64[] format_counter     # telemetry format number
uint64[] obt_ticks          # OBT at the start of the format, ticks
float64[] utc_emit_s        # UTC at which the format left the satellite, POSIX s
float64[] tt_s              # the same instant in TT, s since J2000.0
float64[] light_time_s      # satellite-to-antenna light time removed, s
float64[] delay_correction_s  # correction added on top of the reported receiver delay, s
float64[] delay_sigma_s   # formal error of delay_correction_s, s: 0 for a reference station (and
                          # where flag bit 2 says the delay is not calibrated; bit 3: the bridge's);
                          # may be empty (unknown: 0)
int8[] lockin_seconds       # whole-second tagging error found and removed, s (0 none)
string[] station            # station code
uint8[] flags               # bit 0 below horizon, bit 1 rejected outlier, bit 2 delay not calibrated,
                            # bit 3 delay bridged by the clock
uint32 revision             # 0 first publication; n > 0 re-publishes these formats with a revised station delay correction
uint8 quality               # QUALITY_CUT_SHORT or 0 (nominal)
