# Progress of a replay.
string STATE_WAITING = "waiting"
string STATE_PLAYING = "playing"
string STATE_PAUSED = "paused"
string STATE_FINISHED = "finished"
std_msgs/Header header
string state                # one of the constants above (waiting: for expected consumers)
float64 data_utc_s          # UTC of the last block published, POSIX s
float64 fraction_done       # share of the bag's messages published, 0..1
float64 achieved_rate       # data seconds per wall second over the last interval
uint64 messages_published   # messages published so far
uint64 messages_total       # messages selected for playback
