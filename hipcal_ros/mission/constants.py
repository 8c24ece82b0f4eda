"""Timing constants of the mission (seed Table 8.2; CONTRACT.md "Time scales")."""

OSCILLATOR_HZ = 921_600.0
#: Nominal OBT counter rate: the oscillator divided by 4.
OBT_TICK_HZ = 230_400.0
#: One telemetry format = 256 telemetry frames of 1/24 s = 10.6667 s.
FORMAT_TICKS = 2_457_600
#: One observational frame = 32/15 s.
FRAME_TICKS = 491_520
#: One thruster on-time unit = 1/75 s.
THRUSTER_UNIT_TICKS = 3_072
THRUSTER_UNIT_S = 1.0 / 75.0
#: One gyro readout = 16/15 s; two are summed per observational frame.
GYRO_READOUT_TICKS = FRAME_TICKS // 2

#: TT - TAI, s.
TT_MINUS_TAI_S = 32.184
#: POSIX seconds of J2000.0 expressed on the TT scale is not a POSIX instant; see mission.timescales.
J2000_JD = 2451545.0


def obt_s_from_ticks(obt_ticks):
    """OBT in seconds from the counter (CONTRACT.md: obt_s = obt_ticks / 230400)."""
    return obt_ticks / OBT_TICK_HZ
