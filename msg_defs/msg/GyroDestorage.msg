# One de-storage of a gyro (the idle gyro spun up, run, spun down): its four times on OBT. Between
# spin-up end and spin-down start the idle gyro runs (its rotor's momentum acts on the satellite:
# the torque node treats that stretch apart).
uint8 QUALITY_CUT_SHORT = 1         # published after a stop of the run (signal, replay's ~/stop, a producer
                                    # gone): found in data the stop cut short, not nominal
std_msgs/Header header
uint8 gyro_id                       # gyro number, 1..5
uint64 spin_up_start_obt_ticks      # spin-up starts, OBT ticks (1/230400 s)
uint64 spin_up_end_obt_ticks        # spin-up ends (rotor at speed), OBT ticks
uint64 spin_down_start_obt_ticks    # spin-down starts, OBT ticks
uint64 spin_down_end_obt_ticks      # spin-down ends (rotor stopped), OBT ticks
float64 sigma_s                     # formal error of each of the four times, s
uint32 revision                     # 0 for the first publication, +1 each time later data changes it
uint8 quality                       # QUALITY_CUT_SHORT or 0 (nominal)
