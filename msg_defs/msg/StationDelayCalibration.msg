# Receiver delay correction of a station relative to the reference stations, over a stretch of
# its formats: from one hand-over (timetag node, method "handover"), or bridged by the clock's
# continuity from calibrated passes (clock node, method "clock_bridge": the free zero point the
# clock fit gave a stretch whose delay no hand-over ties).
uint8 QUALITY_CUT_SHORT = 1         # published after a stop of the run (signal, replay's ~/stop, a producer
                                    # gone): solved from the data received before the stop, not nominal
std_msgs/Header header
string reference_station    # station whose delay is taken as correct (clock_bridge: the stations the clock fit is tied to, joined by "+", e.g. "ODW+PER")
string station              # station calibrated
float64 utc_s               # UTC POSIX s of the hand-over (clock_bridge: = valid_from_utc_s)
float64 relative_delay_s    # delay correction to add to the station's reported delay, s
float64 sigma_s             # formal error of relative_delay_s, s (clock_bridge: from the clock fit's covariance, gap term included)
uint32 n_samples            # time tags used (handover: both stations; clock_bridge: the stretch's tags in the fit)
uint8 quality               # QUALITY_CUT_SHORT or 0 (nominal)
string method               # handover | clock_bridge
float64 valid_from_utc_s    # the stretch the correction holds for: emission UTC POSIX s of its first format
float64 valid_to_utc_s      # ... and of its last format
uint32 orbit                # clock_bridge: the ClockSolution orbit whose fit gave it (its own formats only); handover: 0
uint32 revision             # clock_bridge: the revision of that ClockSolution (an orbit's bridges of a later revision supersede all earlier ones); handover: 0
