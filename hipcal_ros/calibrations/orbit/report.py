"""The orbit node's figures (seed Figures 8.1-8.3) and its per-orbit table, from
/hipcal/orbit/events (and the raw ephemeris for the perigee's longitude and local time)."""
from __future__ import annotations

import numpy as np

from ...blocks import OrbitEvent
from ...report.data import EPHEMERIS_TOPIC
from ...report.registry import Skip, Table, figure, table
from ...report.style import TRUTH, day, day_axis, legend, new_axes, plain_y, residual_axis
from ...topics import ORBIT_EVENTS

EVENTS = ORBIT_EVENTS


def latest_events(blocks) -> dict[tuple[int, str], OrbitEvent]:
    """(orbit, kind) -> the last event published for it (a republication replaces one)."""
    out: dict[tuple[int, str], OrbitEvent] = {}
    for e in blocks:
        out[(int(e.orbit), str(e.kind))] = e
    return dict(sorted(out.items(), key=lambda kv: kv[1].utc_s))


def _of_kind(events, kind):
    return [e for (_, k), e in events.items() if k == kind]


def _completed(events):
    """Apogees that close an orbit (carry eq. 8.1's quantities of the orbit before)."""
    return [e for e in _of_kind(events, "apogee") if e.period_s > 0]


def _nearest(values: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index of the nearest of ``values`` (sorted) to each target."""
    if values.size == 0:
        return np.zeros(targets.shape, int)
    i = np.clip(np.searchsorted(values, targets), 1, max(values.size - 1, 1))
    lo = np.clip(i - 1, 0, values.size - 1)
    hi = np.clip(i, 0, values.size - 1)
    return np.where(np.abs(values[lo] - targets) <= np.abs(values[hi] - targets), lo, hi)


def _truth_orbits(truth):
    """Truth per orbit with its start apogee and perigee time (None without truth)."""
    if truth is None or not len(truth.orbit_events.orbits.get("apogee_utc_s", [])):
        return None
    o = truth.orbit_events.orbits
    ev = truth.orbit_events
    perigee = {int(n): u for n, k, u in zip(ev.orbit, ev.kind, ev.utc_s) if k == "perigee"}
    per_utc = np.array([perigee.get(int(n), np.nan) for n in o["orbit"]])
    return dict(o, perigee_utc_s=per_utc)


@figure("orbit_period_perigee", topics=[EVENTS],
        title="Orbital period and perigee height (cf. seed Figures 8.1, 8.2)")
def period_and_perigee(fig, data, truth):
    """Orbital period (apogee to apogee) of each complete orbit at the orbit's middle, and
    the perigee height above the Earth's equatorial radius at each perigee; with the truth,
    the simulator's values overlaid and the estimate minus the truth below each."""
    events = latest_events(data[EVENTS])
    apo = _completed(events)
    per = _of_kind(events, "perigee")
    if not apo and not per:
        raise Skip("no complete orbit and no perigee in the orbit events")
    t_apo = np.array([e.utc_s - e.period_s / 2 for e in apo])
    period = np.array([e.period_s for e in apo])
    t_per = np.array([e.utc_s for e in per])
    height_km = np.array([e.altitude_m for e in per]) / 1e3
    to = _truth_orbits(truth)
    axes = new_axes(fig, 4 if to is not None else 2,
                    height_ratios=[3, 1.4, 3, 1.4] if to is not None else None)
    ax_p, ax_h = (axes[0], axes[2]) if to is not None else axes
    plotted = {"period": int(period.size), "perigee_height": int(height_km.size)}
    ax_p.plot(day(t_apo), period, "o-", ms=4, label="estimated (orbit node)")
    ax_p.set_ylabel("period (s)")
    ax_h.plot(day(t_per), height_km, "s-", ms=4, color="tab:orange", label="estimated")
    ax_h.set_ylabel("perigee height (km)")
    for ax in (ax_p, ax_h):
        plain_y(ax)
    if to is not None:
        mid = (to["apogee_utc_s"] + to["next_apogee_utc_s"]) / 2
        ax_p.plot(day(mid), to["period_s"], **TRUTH)
        ok = np.isfinite(to["perigee_utc_s"])
        ax_h.plot(day(to["perigee_utc_s"][ok]), to["perigee_height_m"][ok] / 1e3, **TRUTH)
        k = _nearest(mid, t_apo)
        axes[1].plot(day(t_apo), period - to["period_s"][k], "o", ms=4)
        axes[1].set_ylabel("period −\ntruth (s)")
        kp = _nearest(to["perigee_utc_s"][ok], t_per)
        axes[3].plot(day(t_per), (height_km - to["perigee_height_m"][ok][kp] / 1e3) * 1e3,
                     "s", ms=4, color="tab:orange")
        axes[3].set_ylabel("height −\ntruth (m)")
        for ax in (axes[1], axes[3]):
            residual_axis(ax)
        plotted.update(period_truth=int(mid.size), perigee_height_truth=int(ok.sum()),
                       period_residual=int(period.size), perigee_height_residual=int(t_per.size))
    legend(ax_p)
    legend(ax_h)
    day_axis(axes[-1])
    return plotted


def local_solar_time_h(sat_gcrs_m: np.ndarray, sun_gcrs_m: np.ndarray) -> np.ndarray:
    """Local (apparent) solar time under the satellite, hours: 12 h plus the hour angle of
    the Sun's meridian to the satellite's, (alpha_sat - alpha_sun) / 15 deg per hour
    (seed Figure 8.2, middle; 12 h is mid-day)."""
    a_sat = np.arctan2(sat_gcrs_m[:, 1], sat_gcrs_m[:, 0])
    a_sun = np.arctan2(sun_gcrs_m[:, 1], sun_gcrs_m[:, 0])
    return np.mod(12.0 + (a_sat - a_sun) * 12.0 / np.pi, 24.0)


def perigee_geometry(perigee_utc_s: np.ndarray, ephemeris) -> tuple[np.ndarray, np.ndarray,
                                                                       np.ndarray]:
    """(utc_s, geographic longitude deg, local solar time h) of the perigees that the
    ephemeris samples cover (cubic Hermite interpolation of the states)."""
    from ...mission.geometry import celestial_to_terrestrial, sun_geocentric_m
    from ...mission.light_time import hermite_state
    utc = np.concatenate([b.utc_s for b in ephemeris])
    order = np.unique(utc, return_index=True)[1]
    pos = np.concatenate([b.position_m for b in ephemeris])[order]
    vel = np.concatenate([b.velocity_m_s for b in ephemeris])[order]
    utc = utc[order]
    t = perigee_utc_s[(perigee_utc_s >= utc[0]) & (perigee_utc_s <= utc[-1])]
    if t.size == 0:
        return t, t, t
    sat, _ = hermite_state(t, utc, pos, vel)
    sun, _ = sun_geocentric_m(t)
    itrs = np.einsum("nij,nj->ni", celestial_to_terrestrial(t), sat)
    lon = np.degrees(np.arctan2(itrs[:, 1], itrs[:, 0]))
    return t, lon, local_solar_time_h(sat, sun)


@figure("perigee_longitude_local_time", topics=[EVENTS, EPHEMERIS_TOPIC],
        title="Perigee longitude and local solar time (cf. seed Figure 8.2)", size_in=(10, 5.5))
def perigee_local_time(fig, data, truth):
    """Geographic longitude of each perigee passage (labels: orbit number modulo 9, as in
    the seed) and the local solar time under the satellite there (dashed: mid-day), from the
    perigee times of the orbit node and the satellite position interpolated in the raw
    ephemeris."""
    per = _of_kind(latest_events(data[EVENTS]), "perigee")
    t, lon, lst = perigee_geometry(np.array([e.utc_s for e in per]), data[EPHEMERIS_TOPIC])
    if t.size == 0:
        raise Skip("no perigee inside the span of the ephemeris")
    orbits = np.array([e.orbit for e in per if e.utc_s in set(t.tolist())])
    ax_lon, ax_lst = new_axes(fig, 2)
    ax_lon.plot(day(t), lon, "o", ms=5)
    for x, y, n in zip(day(t), lon, orbits):
        ax_lon.annotate(str(int(n) % 9), (x, y), textcoords="offset points", xytext=(5, 4),
                        fontsize="small")
    ax_lon.set_ylim(-180, 180)
    ax_lon.set_yticks(np.arange(-180, 181, 90))
    ax_lon.set_ylabel("longitude (deg E)")
    ax_lst.plot(day(t), lst, "o", ms=5, color="tab:orange")
    ax_lst.axhline(12, color="0.4", ls="--", lw=0.8)
    ax_lst.set_ylim(0, 24)
    ax_lst.set_yticks(np.arange(0, 25, 6))
    ax_lst.set_ylabel("local solar time (h)")
    day_axis(ax_lst)
    return {"longitude": int(t.size), "local_time": int(t.size)}


@figure("eclipses_exposure", topics=[EVENTS],
        title="Eclipse lengths and exposure factor (cf. seed Figure 8.3, eq. 8.1)")
def eclipses_and_exposure(fig, data, truth):
    """Length of each eclipse (half the solar disc hidden) at its exit, and the exposure
    factor E_x = (T_orb − T_ecl) / (T_orb d²) of each complete orbit (eq. 8.1, from the
    apogee events); with the truth, the simulator's values per orbit (its eclipse edges
    root-found, exact to the ms) and the differences."""
    events = latest_events(data[EVENTS])
    exits = [e for e in _of_kind(events, "eclipse_exit") if e.eclipse_duration_s > 0]
    apo = [e for e in _completed(events) if e.exposure_factor > 0]
    if not exits and not apo:
        raise Skip("no eclipse and no complete orbit in the orbit events")
    t_ecl = np.array([e.utc_s for e in exits])
    ecl_min = np.array([e.eclipse_duration_s for e in exits]) / 60
    t_apo = np.array([e.utc_s - e.period_s / 2 for e in apo])
    ex = np.array([e.exposure_factor for e in apo])
    to = _truth_orbits(truth)
    axes = new_axes(fig, 4 if to is not None else 2,
                    height_ratios=[3, 1.4, 3, 1.4] if to is not None else None)
    ax_e, ax_x = (axes[0], axes[2]) if to is not None else axes
    ax_e.plot(day(t_ecl), ecl_min, "o", ms=5, label="eclipse length (eclipse exit)")
    ax_e.set_ylabel("eclipse (min)")
    ax_x.plot(day(t_apo), ex, "o-", ms=4, color="tab:orange", label="estimated")
    ax_x.set_ylabel("exposure factor E_x")
    plain_y(ax_x)
    plotted = {"eclipse_length": int(ecl_min.size), "exposure_factor": int(ex.size)}
    if to is not None:
        mid = (to["apogee_utc_s"] + to["next_apogee_utc_s"]) / 2
        has = to["eclipse_s"] > 0
        ax_e.plot(day(to["perigee_utc_s"][has]), to["eclipse_s"][has] / 60, "x", color="0.25",
                  ms=7, label="truth (per orbit)")
        ax_x.plot(day(mid), to["exposure_factor"], **TRUTH)
        k = _nearest(mid, t_apo)
        t_orb = np.array([e.eclipse_s for e in apo])
        axes[1].plot(day(t_apo), t_orb - to["eclipse_s"][k], "o", ms=4)
        axes[1].set_ylabel("T_ecl −\ntruth (s)")
        axes[3].plot(day(t_apo), (ex - to["exposure_factor"][k]) * 1e6, "o", ms=4,
                     color="tab:orange")
        axes[3].set_ylabel("E_x − truth\n(10⁻⁶)")
        for ax in (axes[1], axes[3]):
            residual_axis(ax)
        plotted.update(eclipse_truth=int(has.sum()), exposure_factor_truth=int(mid.size),
                       eclipse_residual=int(t_apo.size), exposure_factor_residual=int(t_apo.size))
    legend(ax_e)
    legend(ax_x)
    day_axis(axes[-1])
    return plotted


@table("orbit_table", topics=[EVENTS], title="Orbits (orbit node)", optional=[EPHEMERIS_TOPIC])
def orbit_table(data, truth) -> Table:
    """One row per orbit with a start apogee: its period, perigee height, time in eclipse,
    Sun distance and exposure factor (eq. 8.1; from the apogee that ends it); with the
    ephemeris, the perigee's longitude and local solar time."""
    events = latest_events(data[EVENTS])
    starts = {o: e for (o, k), e in events.items() if k == "apogee"}
    if not starts:
        raise Skip("no apogee in the orbit events")
    geometry: dict[float, tuple[float, float]] = {}
    if EPHEMERIS_TOPIC in data:
        t, lon, lst = perigee_geometry(np.array([e.utc_s for e in _of_kind(events, "perigee")]),
                                       data[EPHEMERIS_TOPIC])
        geometry = {float(u): (float(a), float(b)) for u, a, b in zip(t, lon, lst)}
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    fmt = ["{}", "{:.4f}", "{:.3f}", "{:.3f}", "{:.2f}", "{:.6f}", "{:.6f}", "{:.1f}", "{:.2f}"]
    for o, start in sorted(starts.items()):
        end = starts.get(o + 1)
        closing = end if end is not None and end.period_s > 0 else None
        per = events.get((o, "perigee"))
        lon_lst = geometry.get(float(per.utc_s)) if per is not None else None
        v = (o, float(day(start.utc_s)),
             closing.period_s if closing is not None else None,
             per.altitude_m / 1e3 if per is not None else None,
             closing.eclipse_s / 60 if closing is not None else None,
             closing.sun_distance_au if closing is not None else None,
             closing.exposure_factor if closing is not None else None) + (
            (lon_lst if lon_lst is not None else (None, None)) if geometry else ())
        values.append(v)
        rows.append(tuple("–" if x is None else f.format(x) for f, x in zip(fmt, v)))
    columns = ("orbit", "apogee (mission day)", "period (s)", "perigee height (km)",
               "eclipse (min)", "d (AU)", "E_x") + (
        ("perigee longitude (deg E)", "perigee local time (h)") if geometry else ())
    return Table(columns, rows, values,
                 note="– : the orbit's end (next apogee) or its perigee is not in the bag"
                 + (" (or not inside the ephemeris)." if geometry else "."))
