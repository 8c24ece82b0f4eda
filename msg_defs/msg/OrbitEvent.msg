# An orbit event found from the ephemeris.
string APOGEE = "apogee"
string PERIGEE = "perigee"
string ECLIPSE_ENTRY = "eclipse_entry"
string ECLIPSE_EXIT = "eclipse_exit"
uint8 OBT_NO_TIME = 1        # no corrected time within reach of the event: obt_ticks is 0
uint8 OBT_UNCALIBRATED = 2   # a format used had a station delay no hand-over had calibrated yet
uint8 OBT_IN_GAP = 4         # the event fell in a gap of the tags: interpolated across it
uint8 OBT_EXTRAPOLATED = 8   # tags on one side of the event only: extrapolated from it
uint8 QUALITY_CUT_SHORT = 32 # published after a stop of the run (signal, replay's ~/stop, a producer gone):
                             # its OBT was timed from a corrected stream the stop cut short, not nominal
std_msgs/Header header
uint32 orbit                # apogee-to-apogee orbit number (increases at each apogee)
string kind                 # one of the constants above
float64 utc_s               # UTC POSIX s of the event (eclipses: half of the solar disc hidden)
uint64 obt_ticks            # OBT of the event, ticks, from the corrected times around it (no clock solution needed; see obt_quality):
                            # against the simulator's truth 0.02-0.03 ms rms with calibrated delays on both sides, 0.5 ms rms
                            # (1.2 ms max) in a gap of the tags or beyond them, 7 ms rms (27 ms max) with delays not calibrated
float64 altitude_m          # height above the Earth's equatorial radius at the event, m
float64 eclipse_duration_s  # for eclipse_exit: length of the eclipse that ended, s; else 0
float64 penumbra_utc_s      # eclipse_entry: penumbra entry; eclipse_exit: penumbra exit; UTC POSIX s (0 else)
float64 umbra_utc_s         # eclipse_entry: umbra entry; eclipse_exit: umbra exit; UTC POSIX s (0: no umbra, or else)
float64 period_s            # apogee: length of the orbit ending here (previous apogee to this one), s; 0 for the first
float64 eclipse_s           # apogee: time in eclipse (half the disc hidden) during that orbit, s (T_ecl of eq. 8.1)
float64 sun_distance_au     # apogee: Earth-Sun distance at that orbit's middle, AU (d of eq. 8.1)
float64 exposure_factor     # apogee: eq. 8.1 for that orbit, dimensionless (0 for the first apogee seen)
float64 obt_sigma_s         # formal error of obt_ticks, s (tag noise, bend, station delay errors; 0 with OBT_NO_TIME)
uint8 obt_quality           # how obt_ticks was found: OBT_* bits above (0: tags on both sides, delays calibrated)
uint8 quality               # QUALITY_CUT_SHORT or 0 (nominal)
