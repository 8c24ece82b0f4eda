# An orbit event found from the ephemeris.
string APOGEE = "apogee"
string PERIGEE = "perigee"
string ECLIPSE_ENTRY = "eclipse_entry"
string ECLIPSE_EXIT = "eclipse_exit"
std_msgs/Header header
uint32 orbit                # apogee-to-apogee orbit number (increases at each apogee)
string kind                 # one of the constants above
float64 utc_s               # UTC POSIX s of the event
uint64 obt_ticks            # OBT of the event, ticks (0 when no clock model was available yet)
float64 altitude_m          # height above the Earth's equatorial radius at the event, m
float64 eclipse_duration_s  # for eclipse_exit: length of the eclipse that ended, s; else 0
