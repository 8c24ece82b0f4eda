# Relative receiver delay of a station against a reference station, from one hand-over.
uint8 QUALITY_CUT_SHORT = 1         # published after a stop of the run (signal, replay's ~/stop, a producer
                                    # gone): the hand-over was solved from the tags received before the stop, not nominal
std_msgs/Header header
string reference_station    # station whose delay is taken as correct
string station              # station calibrated
float64 utc_s               # UTC POSIX s of the hand-over
float64 relative_delay_s    # delay correction to add to the station's reported delay, s
float64 sigma_s             # formal error of relative_delay_s, s
uint32 n_samples            # time tags used (both stations)
uint8 quality               # QUALITY_CUT_SHORT or 0 (nominal)
