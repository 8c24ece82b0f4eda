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

# -- physical constants (SI) ------------------------------------------------------------
C_LIGHT_M_S = 299_792_458.0
MU_EARTH_M3_S2 = 3.986004418e14
R_EARTH_EQ_M = 6_378_137.0
AU_M = 149_597_870_700.0
ARCSEC_RAD = 4.84813681109536e-06
MAS_RAD = ARCSEC_RAD * 1e-3
DEG_RAD = 0.017453292519943295
J2_EARTH = 1.08262668e-3
#: Earth's magnetic dipole moment, A m^2 (IGRF-1990 g10 ~ -29 775 nT).
EARTH_DIPOLE_AM2 = 7.84e22
MU0_OVER_4PI = 1e-7

#: Mission days count from 1989-01-01T00:00 UTC (seed: day 545 gyro switch, day 900 tank change).
MISSION_DAY0_UTC_S = 599_616_000.0
DAY_S = 86_400.0
YEAR_S = 365.25 * DAY_S
