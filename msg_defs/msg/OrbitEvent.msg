# An orbit event found from the ephemeris.
string APOGEE = "apogee"
string PERIGEE = "perigee"
string ECLIPSE_ENTRY = "eclipse_entry"
string ECLIPSE_EXIT = "eclipse_exit"
std_msgs/Header header
uint32 orbit                # apogee-to-apogee orbit number (increases at each apogee)
string kind                 # one of the constants above
float64 utc_s               # UTC POSIX s of the event (eclipses: half of the solar disc hidden)
uint64 obt_ticks            # OBT of the event, ticks (0 when no clock model was available yet)
float64 altitude_m          # height above the Earth's equatorial radius at the event, m
float64 eclipse_duration_s  # for eclipse_exit: length of the eclipse that ended, s; else 0
float64 penumbra_utc_s      # eclipse_entry: penumbra entry; eclipse_exit: penumbra exit; UTC POSIX s (0 else)
float64 umbra_utc_s         # eclipse_entry: umbra entry; eclipse_exit: umbra exit; UTC POSIX s (0: no umbra, or else)
float64 period_s            # apogee: length of the orbit ending here (previous apogee to this one), s; 0 for the first
float64 eclipse_s           # apogee: time in eclipse (half the disc hidden) during that orbit, s (T_ecl of eq. 8.1)
float64 sun_distance_au     # apogee: Earth-Sun distance at that orbit's middle, AU (d of eq. 8.1)
float64 exposure_factor     # apogee: eq. 8.1 for that orbit, dimensionless (0 for the first apogee seen)
