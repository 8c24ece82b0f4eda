"""How much the gyros can add to the attitude reconstruction (seed 8.3, W_n)."""
from __future__ import annotations

import numpy as np

from ...mission.constants import ARCSEC_RAD, FRAME_TICKS, OBT_TICK_HZ

#: seed 8.3: one star-mapper transit every 8 s for the vertical slits and every 16 s for the
#: inclined slits, in each of the two fields of view
VERTICAL_TRANSIT_INTERVAL_S = 8.0
INCLINED_TRANSIT_INTERVAL_S = 16.0
FIELDS_OF_VIEW = 2
#: seed 8.3: typical error of a transit time, as an angle
TRANSIT_ERROR_RAD = 0.05 * ARCSEC_RAD
#: length of the stretch one polynomial of the attitude model covers (assumption: the knot
#: interval of the reconstruction, sim attitude.reconstruction_knot_spacing_s)
STRETCH_S = 60.0


def information_volume(n: int, star_t_s, star_error_rad, gyro_t_s, gyro_noise_rad_s):
    """Total data volume W_n for a polynomial coefficient of degree n (seed 8.3):

        W_n = sum_i t_i^(2n) / <eps_i^2> + sum_j n^2 t_j^(2n-2) / <v^2>,

    star-mapper transits at t_i with errors eps_i (angles) and gyro readings at t_j with noise
    v (rates); times from the middle of the stretch. Returns (star part, gyro part)."""
    ts = np.asarray(star_t_s, float)
    tg = np.asarray(gyro_t_s, float)
    eps2 = np.broadcast_to(np.asarray(star_error_rad, float) ** 2, ts.shape)
    v2 = np.broadcast_to(np.asarray(gyro_noise_rad_s, float) ** 2, tg.shape)
    star = float(np.sum(ts ** (2 * n) / eps2))
    gyro = float(np.sum(n * n * tg ** (2 * n - 2) / v2)) if n > 0 else 0.0
    return star, gyro


def gyro_information_share(gyro_noise_rad_s: float, degrees=(1, 2, 3), *, stretch_s: float = STRETCH_S,
                           axis: str = "z", reading_s: float = FRAME_TICKS / OBT_TICK_HZ,
                           transit_error_rad: float = TRANSIT_ERROR_RAD):
    """Share of the gyro in W_n, gyro / (star + gyro), for each degree, over one stretch.

    The transits are at the seed's mean density (z, along scan: the vertical slits, one per
    8 s per field of view; x/y, across scan: the inclined slits, one per 16 s per field),
    readings one per ``reading_s``, both spread evenly over [-stretch/2, stretch/2]. The
    gyro's share grows for short stretches, low gyro noise and fewer stars (seed: "in
    particular for the z axis position")."""
    interval = VERTICAL_TRANSIT_INTERVAL_S if axis == "z" else INCLINED_TRANSIT_INTERVAL_S
    n_star = max(int(round(stretch_s * FIELDS_OF_VIEW / interval)), 1)
    n_gyro = max(int(round(stretch_s / reading_s)), 1)
    half = 0.5 * stretch_s
    ts = -half + (np.arange(n_star) + 0.5) * stretch_s / n_star
    tg = -half + (np.arange(n_gyro) + 0.5) * stretch_s / n_gyro
    out = {}
    for n in degrees:
        star, gyro = information_volume(n, ts, transit_error_rad, tg, gyro_noise_rad_s)
        out[n] = gyro / (star + gyro)
    return out
