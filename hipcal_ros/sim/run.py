"""``hipcal simulate``: run the truth model chunk by chunk and write DIR/raw (rosbag2 bag of
the raw topics) and DIR/truth (what the estimators estimate; see truth.TRUTH_README)."""
from __future__ import annotations

import heapq
import pathlib
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from ..bag import BagWriter, cdr
from ..mission.constants import DAY_S, FORMAT_TICKS, FRAME_TICKS, MISSION_DAY0_UTC_S, OBT_TICK_HZ
from ..mission.timescales import utc_s_from_iso
from ..topics import RAW_TOPICS
from .clock import ThermalClock
from .dynamics import AttitudeSim
from .ground import GroundSegment, operations_end_utc_s
from .gyros import GyroReadout, GyroSchedule
from .hits import scenario_hits
from .orbit import EphemerisError, TruthOrbit
from .reconstruction import ReconstructionState, reconstruct
from .scenario import load
from .truth import (
    TagSegments,
    TruthWriter,
    accumulate_orbit_clock,
    accumulate_orbit_gyros,
    orbit_events_in,
    write_truth_tables,
)

TOPIC = {t.type.split("/")[-1]: t for t in RAW_TOPICS}
FRAMES_PER_FORMAT = FORMAT_TICKS // FRAME_TICKS
FRAME_S = FRAME_TICKS / OBT_TICK_HZ



#: Messages whose stamp is this close to the end of the chunk wait for the next one: a later
#: chunk's receipt stamps can precede them by a lock-in error (up to 2 s) plus noise.
HOLDBACK_S = 5.0


def to_the_minute(utc_s: float) -> float:
    """A time as an operations report gives it: to the nearest minute."""
    return float(np.round(utc_s / 60.0) * 60.0)


def receipt_stamps_ms(format_counter, tagged, gst_utc_s, utc_emit_s):
    """Ground receipt time of each format of a chunk, integer ms (CONTRACT.md: raw
    header.stamp): the station's time tag of the format, which holds light time, station delay,
    lock-in error and tag noise. A format no station tagged (only if the scenario keeps
    uncovered telemetry) gets the tags around it interpolated over the format counter, or, with
    no tag in the chunk, its emission time to the second: no better than the ground knew it."""
    counter = np.asarray(format_counter, dtype=float)
    if tagged.any():
        receipt = np.interp(counter, counter[tagged], gst_utc_s)
        receipt[tagged] = gst_utc_s
    else:
        receipt = np.round(utc_emit_s)
    return np.round(receipt * 1000.0).astype(np.int64)


def encode_stamped(type_name: str, stamp_ns: int, fields: dict) -> bytes:
    """Canonical CDR with header.stamp exactly ``stamp_ns`` (a float of POSIX seconds cannot
    hold a whole millisecond exactly: its nanoseconds would come out a few tens off)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    data = bytearray(cdr.encode(type_name, stamp_utc_s=float(sec), **fields))
    # CDR little-endian encapsulation (4 bytes), then Header.stamp: int32 sec, uint32 nanosec
    assert data[:2] == b"\x00\x01" and struct.unpack_from("<i", data, 4)[0] == sec
    struct.pack_into("<I", data, 8, nanosec)
    return bytes(data)


@dataclass
class OpsEvent:
    kind: str
    utc_s: float          # as reported (a de-storage only by its day)
    gyro_id: int = 0
    detail: str = ""
    true_utc_s: float = field(default=np.nan)


def _operations_events(scenario, schedule: GyroSchedule, t_start, t_end, clock, attitude,
                       clock_reported):
    events = []
    for gyro_id, unit in schedule.units.items():
        for lo, hi in unit["active"]:
            for day, kind in ((lo, "gyro_on"), (hi, "gyro_off")):
                t = scenario_day_utc(day)
                if t_start <= t < t_end:
                    events.append(OpsEvent(kind, t, gyro_id, f"gyro {gyro_id} {kind[5:]}", t))
    for d in schedule.destorages:
        day_utc = np.floor(d.spin_up_start / DAY_S) * DAY_S
        events.append(OpsEvent("gyro_destorage", day_utc, d.gyro_id,
                               f"monthly test of idle gyro {d.gyro_id}", d.spin_up_start))
    tank = scenario_day_utc(scenario["thrusters"]["tank_change_day"])
    if t_start <= tank < t_end:
        events.append(OpsEvent("gas_tank_change", tank, 0, "change to gas tank 2", tank))
    for lo, hi in attitude.sun_pointing:
        events.append(OpsEvent("sun_pointing_start", to_the_minute(lo), 0, "z axis to the Sun", lo))
        events.append(OpsEvent("sun_pointing_end", to_the_minute(hi), 0, "back to the scanning law", hi))
    for (t, _size), reported in zip(clock.anomalies, clock_reported):
        # the report says what happened and when, to the minute; the shift is for the clock
        # calibration to find. Not every anomaly was reported (issue 23.4)
        if reported:
            events.append(OpsEvent("heater_anomaly", to_the_minute(t), 0, "heater problem", t))
    return sorted(events, key=lambda e: e.utc_s)


def anomalies_reported(clock_cfg: dict, anomalies, t_start: float, rng) -> list[bool]:
    """Whether an operations report mentions each heater anomaly: a listed one unless it says
    ``reported: false``; a random one with probability 1 - ``heater_anomaly_unreported_fraction``
    (issue 23.4: the clock must find a shift no report announces)."""
    from .clock import event_utc_s
    listed = {event_utc_s(a, t_start): bool(a.get("reported", True))
              for a in clock_cfg.get("heater_anomalies") or []}
    fraction = float(clock_cfg.get("heater_anomaly_unreported_fraction", 0.0))
    return [listed[t] if t in listed else bool(rng.random() >= fraction) for t, _ in anomalies]


def scenario_day_utc(day: float) -> float:
    """UTC POSIX s of a mission day number."""
    return MISSION_DAY0_UTC_S + day * DAY_S


def _block_slices(keys, edges):
    """Indices of ``keys`` (sorted) falling in each [edges[i], edges[i+1])."""
    bounds = np.searchsorted(keys, edges)
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


def chunk_plan(clock, scenario: dict, t_end: float):
    """The chunks of a run: (first frame OBT ticks, frames, end ticks, start UTC, end UTC)
    each, the clock extended over each before it is yielded. Chunks hold whole blocks; the
    first starts on a format boundary, the last ends with the format that holds ``t_end``.
    The main process and the attitude worker (sim.pipeline) walk the same plan."""
    block_frames = max(FRAMES_PER_FORMAT, int(round(scenario["block_s"] / FRAME_S
                                                    / FRAMES_PER_FORMAT)) * FRAMES_PER_FORMAT)
    chunk_frames = max(block_frames, int(scenario["chunk_s"] / FRAME_S) // block_frames * block_frames)
    obt0 = int(scenario["clock"]["obt_start_ticks"])
    frame_ticks = -(-obt0 // FORMAT_TICKS) * FORMAT_TICKS   # start on a format boundary
    while True:
        chunk_start_utc = float(clock.utc_s(frame_ticks / OBT_TICK_HZ))
        if chunk_start_utc >= t_end:
            return
        clock.extend(chunk_start_utc + chunk_frames * FRAME_S + 3600.0,
                     keep_from=chunk_start_utc - 3600.0)
        end_ticks = frame_ticks + chunk_frames * FRAME_TICKS
        end_utc = float(clock.utc_s(end_ticks / OBT_TICK_HZ))
        n_frames = chunk_frames
        if end_utc > t_end:  # last chunk: whole formats up to the end
            n_formats = int(np.ceil((clock.obt_s(t_end) * OBT_TICK_HZ - frame_ticks) / FORMAT_TICKS))
            n_frames = max(FRAMES_PER_FORMAT, n_formats * FRAMES_PER_FORMAT)
            end_ticks = frame_ticks + n_frames * FRAME_TICKS
            end_utc = float(clock.utc_s(end_ticks / OBT_TICK_HZ))
        yield frame_ticks, n_frames, end_ticks, chunk_start_utc, end_utc
        frame_ticks = end_ticks


def _check_operations(scenario: dict, start: str, days: float) -> None:
    """Refuse a span that runs past the end of operations (ValueError, one line): after the
    last station's validity the ground receives nothing, and a bag of telemetry that no
    station could have received would leak (the time tagging rejects every tag of it,
    station_not_valid, and the calibrations wait for orbit events that get no OBT)."""
    if not scenario["ground"].get("enabled", True):
        return
    t_start = utc_s_from_iso(start)
    last = operations_end_utc_s(scenario["stations"])
    if t_start + days * DAY_S > last:
        end = np.datetime64(int(round(t_start + days * DAY_S)), "s")
        stop = np.datetime64(int(round(last)), "s")
        most = max(0.0, (last - t_start) / DAY_S)
        raise ValueError(f"{days:g} days from {start} end at {end}, after the end of operations "
                         f"at {stop} (the last ground station's validity: nothing is received "
                         f"after it); simulate at most {most:.4g} days from {start}, or start "
                         f"earlier")


class MissionStream:
    """The simulated raw telemetry as an iterator of (topic, stamp_ns, canonical CDR bytes)
    in time order, chunk by chunk; the truth goes to ``truth_dir`` as it is made.
    ``summary`` is filled when the iteration ends. ``workers`` >= 2: the attitude runs
    ahead in a process of its own (sim.pipeline; the same bytes)."""

    def __init__(self, truth_dir, days: float, seed: int, start: str | None = None,
                 scenario_path=None, overrides: dict | None = None, progress: bool = False,
                 workers: int = 1):
        self.truth_dir = pathlib.Path(truth_dir)
        self.days, self.seed, self.start = days, seed, start
        self.scenario = load(scenario_path, overrides)
        _check_operations(self.scenario, start or str(self.scenario["start"]), days)
        self.progress = progress
        self.workers = workers
        self.summary: dict | None = None

    def __iter__(self):
        return self._generate()

    def _generate(self):
        days, seed, scenario, progress = self.days, self.seed, self.scenario, self.progress
        start = self.start
        start = start or str(scenario["start"])
        t_start = utc_s_from_iso(start)
        t_end = t_start + days * DAY_S
        streams = np.random.SeedSequence(seed).spawn(8)
        rng_ground, rng_thrusters, rng_recon, rng_gyros = (np.random.default_rng(s) for s in streams[:4])
        orbit = TruthOrbit(scenario["orbit"], t_start, t_end, utc_s_from_iso(str(scenario["mission_start_utc"])))
        clock = ThermalClock(scenario, orbit, t_start, np.random.default_rng(streams[4]), t_end)
        # the world's extra imperfections draw from streams of their own, so each leaves
        # every other draw of a seed as it was
        rng_ephemeris, rng_refs, rng_tags, rng_heater = (
            np.random.default_rng(s) for s in streams[5].spawn(4))
        ephemeris = EphemerisError(scenario["orbit"].get("ephemeris_error") or {}, orbit, rng_ephemeris)
        schedule = GyroSchedule(scenario["gyros"], t_start, t_end)
        ground = GroundSegment(scenario, rng_ground, rng_extra=rng_refs)
        attitude = AttitudeSim(scenario, orbit, clock, schedule, t_start, rng_thrusters,
                               scenario_hits(scenario, streams, t_start, t_end))
        gyro_seeds = np.random.SeedSequence(int(rng_gyros.integers(2**63))).spawn(len(schedule.units))
        readouts = {gid: GyroReadout(gid, unit, scenario["gyros"], np.random.default_rng(s))
                    for (gid, unit), s in zip(sorted(schedule.units.items()), gyro_seeds)}
        anomaly_reported = anomalies_reported(scenario["clock"], clock.anomalies, t_start, rng_heater)
        events = _operations_events(scenario, schedule, t_start, t_end, clock, attitude,
                                     anomaly_reported)
        recon_state = ReconstructionState()   # chunks' attitude fits join (issue 20)

        self.truth_dir.mkdir(parents=True, exist_ok=True)
        truth = TruthWriter(self.truth_dir)

        block_frames = max(FRAMES_PER_FORMAT, int(round(scenario["block_s"] / FRAME_S
                                                        / FRAMES_PER_FORMAT)) * FRAMES_PER_FORMAT)
        eph_step = scenario["orbit"]["ephemeris_step_s"]
        eph_block = scenario["ephemeris_block_s"]
        next_eph = np.ceil(t_start / eph_step) * eph_step
        counts = {t.name: 0 for t in RAW_TOPICS}
        n_firings = 0
        event_index = 0
        pending: list = []   # heap of (stamp_ns, sequence, type, fields) not yet written
        sequence = 0
        clock_stats: dict[int, list] = {}
        tables = {"tag_segments": TagSegments(), "orbit_events": [], "clock_breaks": [],
                  "gyro_stats": {}, "constant_stats": {}}
        bar = _progress(days, progress)
        source = attitude
        if self.workers >= 2:
            from .pipeline import AttitudeWorker
            source = AttitudeWorker(scenario, seed, t_start, t_end)
        cpu_loop = time.process_time()
        for frame_ticks, n_frames, end_ticks, chunk_start_utc, end_utc in chunk_plan(
                clock, scenario, t_end):
            messages = []

            # -- attitude, gyros, thrusters ----------------------------------------------------
            chunk = source.run(frame_ticks, n_frames)
            format_counter = np.arange(frame_ticks // FORMAT_TICKS, end_ticks // FORMAT_TICKS,
                                       dtype=np.uint64)
            format_obt = format_counter * np.uint64(FORMAT_TICKS)
            utc_emit = clock.utc_s(format_obt.astype(float) / OBT_TICK_HZ)
            sat_emit, _ = orbit.state(utc_emit, velocity=False)
            chosen, _ = ground.track(utc_emit, sat_emit)
            tagged = chosen >= 0
            tag_keep, gst, lt, reported, correction, lockin, stations = ground.tags(utc_emit, sat_emit, chosen)
            receipt_ms = receipt_stamps_ms(format_counter, tagged, gst, utc_emit)
            first_format = int(format_counter[0])

            def stamp_ns(obt_ticks):
                """Receipt time of the format holding a sample at ``obt_ticks``, ns."""
                return int(receipt_ms[int(obt_ticks) // FORMAT_TICKS - first_format]) * 1_000_000
            covered = (np.repeat(tagged, FRAMES_PER_FORMAT) if scenario["ground"]["drop_uncovered_telemetry"]
                       else np.ones(n_frames, dtype=bool))
            q_rec, w_rec = reconstruct(chunk, scenario["attitude"], rng_recon, recon_state)
            mid_ticks = chunk.frame_ticks + FRAME_TICKS // 2
            block_edges = chunk.frame_ticks[0] + np.arange(0, n_frames + block_frames, block_frames) * FRAME_TICKS
            block_edges = np.minimum(block_edges, end_ticks)
            block_edges = np.unique(block_edges)
            frame_slices = _block_slices(chunk.frame_ticks, block_edges)
            for sl in frame_slices:
                keep = np.flatnonzero(covered[sl]) + sl.start
                if keep.size:
                    messages.append(("AttitudeBlock", stamp_ns(mid_ticks[keep[0]]), dict(
                        obt_ticks=mid_ticks[keep].astype(np.uint64), qx=q_rec[keep, 0],
                        qy=q_rec[keep, 1], qz=q_rec[keep, 2], qw=q_rec[keep, 3],
                        wx_rad_s=w_rec[keep, 0], wy_rad_s=w_rec[keep, 1], wz_rad_s=w_rec[keep, 2])))
            temperature = clock.temperature_at(chunk.mid_utc_s)
            # per-orbit mean of the constant torques (with the 57-day and perigee terms) for
            # the truth's x/y/z:const
            frame_orbits = orbit.orbit_number(chunk.mid_utc_s)
            for number in np.unique(frame_orbits):
                sel = frame_orbits == number
                entry = tables["constant_stats"].setdefault(
                    int(number), [0, np.zeros(3), np.zeros(3), np.zeros(3)])
                entry[0] += int(sel.sum())
                entry[1] += chunk.torque_parts["constant"][sel].sum(axis=0)
                entry[2] += chunk.rotor_momentum[sel].sum(axis=0)
                # the rotors' w x h with the true rates (the limit cycle's mean rates and w_z
                # off the nominal spin move the orbit's mean torque too)
                entry[3] += np.cross(chunk.w_mid[sel], chunk.rotor_momentum[sel]).sum(axis=0)
            series_gyro = {}
            for gid, readout in readouts.items():
                active = schedule.active(gid, chunk.mid_utc_s)
                counts_g, true_rate, drift, scale = readout.read(
                    chunk.angles, chunk.mid_utc_s, temperature, schedule.failing(gid, chunk.mid_utc_s))
                accumulate_orbit_gyros(tables["gyro_stats"], orbit.orbit_number(chunk.mid_utc_s),
                                       gid, drift, active, scale)
                series_gyro.update({f"gyro{gid}_true_rate_rad_s": true_rate,
                                    f"gyro{gid}_drift_rad_s": drift.astype(np.float32),
                                    f"gyro{gid}_noise_scale": scale.astype(np.float32),
                                    f"gyro{gid}_active": active})
                for sl in frame_slices:
                    keep = np.flatnonzero(covered[sl] & active[sl]) + sl.start
                    if keep.size:
                        messages.append(("GyroBlock", stamp_ns(chunk.frame_ticks[keep[0]]), dict(
                            gyro_id=gid, quantum_rad=float(scenario["gyros"]["quantum_rad"]),
                            integration_s=float(scenario["gyros"]["integration_s"]),
                            obt_ticks=chunk.frame_ticks[keep].astype(np.uint64), counts=counts_g[keep])))
            fire_ticks = np.array([f.frame_ticks for f in chunk.firings], dtype=np.int64)
            fire_frame = (fire_ticks - chunk.frame_ticks[0]) // FRAME_TICKS
            fire_frame = np.clip(fire_frame, 0, n_frames - 1)
            fire_seen = covered[fire_frame] if len(fire_frame) else np.zeros(0, bool)
            for f in chunk.firings:
                truth.firings[1].writerow([f.frame_ticks, f"{f.utc_s:.6f}", f.thruster, f.units,
                                           *(f"{v:.6e}" for v in f.delta_omega)])
            n_firings += len(chunk.firings)
            for h in chunk.hits:   # the truth only: no message, no operations report
                truth.hits[1].writerow([h.kind, f"{h.applied_utc_s:.6f}", h.frame_obt_ticks,
                                        f"{h.utc_s:.6f}", *(f"{v:.6e}" for v in h.jump_rad_s)])
            for sl in _block_slices(fire_ticks, block_edges):
                idx = [i for i in range(sl.start, sl.stop) if fire_seen[i]]
                if idx:
                    messages.append(("ThrusterBlock", stamp_ns(fire_ticks[idx[0]]), dict(
                        obt_ticks=fire_ticks[idx].astype(np.uint64),
                        thruster=np.array([chunk.firings[i].thruster for i in idx], np.uint8),
                        on_time_units=np.array([chunk.firings[i].units for i in idx], np.uint16))))

            # -- time tags ---------------------------------------------------------------------
            tag_counter = format_counter[tag_keep]
            tables["tag_segments"].add(format_counter, tagged, stations, correction, lockin, utc_emit)
            chunk_end = min(end_utc, t_end)
            tables["orbit_events"] += orbit_events_in(orbit, clock, chunk_start_utc, chunk_end,
                                                      attitude.shadow)
            for (t_anomaly, size), was_reported in zip(clock.anomalies, anomaly_reported):
                if chunk_start_utc <= t_anomaly < chunk_end:
                    duration = scenario["clock"]["heater_shift_duration_s"]
                    # TT - OBT changes by -size (OBT gains size) over the shift
                    tables["clock_breaks"].append([f"{t_anomaly:.3f}", f"{float(clock.obt_s(t_anomaly + duration / 2)):.6f}",
                                                   f"{-size:.6f}", duration,
                                                   "heater_anomaly" if was_reported
                                                   else "heater_anomaly_unreported"])
            format_edges = block_edges // FORMAT_TICKS
            stations = np.asarray(stations)
            for sl in _block_slices(tag_counter.astype(np.int64), format_edges):
                if sl.stop > sl.start:
                    messages.append(("TimeTagBlock", stamp_ns(tag_counter[sl.start] * FORMAT_TICKS), dict(
                        format_counter=tag_counter[sl], obt_ticks=tag_counter[sl] * np.uint64(FORMAT_TICKS),
                        gst_utc_s=gst[sl], reported_delay_s=reported[sl], station=stations[sl].tolist())))

            # -- ephemeris ---------------------------------------------------------------------
            eph_t = np.arange(next_eph, min(end_utc, t_end + eph_step), eph_step)
            if eph_t.size:
                next_eph = eph_t[-1] + eph_step
                pos, vel = ephemeris.published(eph_t)   # ESOC's orbit, not the truth
                for sl in _block_slices(eph_t, np.arange(np.floor(eph_t[0] / eph_block) * eph_block,
                                                        eph_t[-1] + 2 * eph_block, eph_block)):
                    if sl.stop > sl.start:
                        # not telemetry: ESOC's ephemeris, stamped with its first epoch
                        messages.append(("EphemerisBlock", int(round(eph_t[sl.start] * 1e3)) * 1_000_000, dict(
                            utc_s=eph_t[sl], x_m=pos[sl, 0], y_m=pos[sl, 1], z_m=pos[sl, 2],
                            vx_m_s=vel[sl, 0], vy_m_s=vel[sl, 1], vz_m_s=vel[sl, 2])))

            # -- operations events -------------------------------------------------------------
            while event_index < len(events) and events[event_index].utc_s < end_utc:
                e = events[event_index]
                messages.append(("OperationsEvent", int(round(e.utc_s * 1e3)) * 1_000_000, dict(kind=e.kind, utc_s=e.utc_s,
                                                                   gyro_id=e.gyro_id, detail=e.detail)))
                event_index += 1

            # in receipt-time order across chunks: hold back what a later chunk may precede
            for type_name, stamp, fields in messages:
                heapq.heappush(pending, (stamp, sequence, type_name, fields))
                sequence += 1
            horizon_ns = int((end_utc - HOLDBACK_S) * 1e9)
            while pending and pending[0][0] < horizon_ns:
                stamp, _, type_name, fields = heapq.heappop(pending)
                topic = TOPIC[type_name]
                yield topic.name, stamp, encode_stamped(topic.type, stamp, fields)
                counts[topic.name] += 1

            clock_sel = (clock.t >= chunk_start_utc) & (clock.t < end_utc)
            accumulate_orbit_clock(clock_stats, orbit.orbit_number(clock.t[clock_sel]),
                                    clock.rate[clock_sel], clock.temperature[clock_sel])
            if scenario["truth_series"]:
                truth.series(
                    frame_obt_ticks=chunk.frame_ticks, mid_utc_s=chunk.mid_utc_s, w_true_rad_s=chunk.w_mid,
                    q_true=chunk.q_mid, rotor_momentum_nms=chunk.rotor_momentum.astype(np.float32),
                    spin_phase_rad=chunk.spin_phase, sunlit=chunk.sunlit,
                    sun_distance_au=chunk.sun_distance_au, error_rad=chunk.error, covered=covered,
                    **{f"torque_{k}_nm": v.astype(np.float32) for k, v in chunk.torque_parts.items()},
                    **series_gyro,
                    format_counter=format_counter, format_utc_emit_s=utc_emit, format_tagged=tagged,
                    tag_light_time_s=lt, tag_delay_correction_s=correction, tag_lockin_s=lockin,
                    tag_outlier_s=ground.tag_outlier_s,
                    clock_utc_s=clock.t[clock_sel], clock_temperature=clock.temperature[clock_sel],
                    clock_rate=clock.rate[clock_sel],
                    clock_utc_minus_obt_s=clock.utc_minus_obt_s(clock.t[clock_sel]),
                    clock_tt_minus_obt_s=clock.tt_minus_obt_s(clock.t[clock_sel]))
            bar.update(min(end_utc, t_end) - chunk_start_utc)
        if source is not attitude:
            source.finish(attitude)   # the worker's recoveries, for the truth's events
        while pending:
            stamp, _, type_name, fields = heapq.heappop(pending)
            topic = TOPIC[type_name]
            yield topic.name, stamp, encode_stamped(topic.type, stamp, fields)
            counts[topic.name] += 1
        bar.close()
        cpu = {"start": cpu_loop, "loop": time.process_time() - cpu_loop}
        truth.close()
        write_truth_tables(truth, scenario, seed, start, days, orbit, clock_stats, ground, events,
                            readouts, attitude, t_start, t_end, tables)
        self.summary = {"messages": counts, "firings": n_firings, "passes": len(ground.passes),
                        "lockins": sum(1 for p in ground.passes if p.lockin_s),
                        "truth": str(self.truth_dir),
                        # CPU s of this process up to the first chunk and over the chunks
                        # (and the attitude worker's, with its threads'): for the benches
                        "cpu": {"main": cpu, "worker": getattr(source, "cpu", {})}}


def simulate(out, days: float, seed: int, start: str | None = None, scenario_path=None,
             overrides: dict | None = None, progress: bool = True, workers: int = 1,
             chunk_days: float = 0.0) -> dict:
    """Simulate ``days`` of mission from ``start`` into out/raw (bag) and out/truth; returns a
    summary dict. ``workers`` >= 2 runs the attitude in a process of its own (same bytes);
    ``chunk_days`` > 0 splits the bag into files of that many days of receipt time each
    (raw_0.mcap, raw_1.mcap, ...: a mission archive in pieces a reader can take one by one)."""
    out = pathlib.Path(out)
    stream = MissionStream(out / "truth", days, seed, start, scenario_path, overrides, progress,
                           workers)
    with BagWriter(out / "raw", split_duration_s=chunk_days * DAY_S) as writer:
        for topic in RAW_TOPICS:
            writer.add_topic(topic.name, topic.type, [topic.qos])
        for topic, stamp_ns, data in stream:
            writer.write(topic, data, stamp_ns)
    return {**(stream.summary or {}), "bag": str(out / "raw")}


def _progress(days, enabled):
    from tqdm import tqdm
    return tqdm(total=days * DAY_S, unit="s", unit_scale=True, desc="simulate",
                disable=not enabled, bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                "{n_fmt}/{total_fmt} data s [{elapsed}<{remaining}]")
