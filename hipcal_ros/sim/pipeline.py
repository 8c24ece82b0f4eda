"""The attitude in a process of its own (``hipcal simulate --workers 2``), exactly as the
sequential run makes it (issue 24.3).

The attitude is the simulator's one inherently sequential heavy part: each chunk starts from
the state the previous chunk's firings left, so chunks cannot be shared out. What it needs —
the orbit, the thermal clock, the gyro schedule, the thrusters' random stream and the
impulsive hits (drawn from their own stream; applied in ``run``, they reach the truth on each
chunk's ``hits``) — is cheap and deterministic, so a worker process builds its own copies from the seed (the same
``SeedSequence`` children as :class:`~hipcal_ros.sim.run.MissionStream`), walks the same
chunk plan (:func:`~hipcal_ros.sim.run.chunk_plan`, with the clock extended as the main
process extends its own) and sends each chunk's :class:`ChunkAttitude` ahead through a
bounded queue, while the main process turns the previous chunk into telemetry and truth; in
the worker a thread prepares the next chunk's state-independent arrays while the current one
integrates. The
bytes are those of the sequential run (tests/unit/test_sim_pipeline.py); memory stays flat
(at most ``AHEAD`` chunks wait).
"""
from __future__ import annotations

import multiprocessing
import queue as queue_module
import traceback

import numpy as np

#: chunks the worker may run ahead of the main process (each ~7 MB pickled for 6 h)
AHEAD = 2


def attitude_world(scenario: dict, seed: int, t_start: float, t_end: float, rng_thrusters=None):
    """(orbit, clock, schedule, attitude) as MissionStream builds them: the orbit, the clock
    from the seed's fifth stream, the gyro schedule and the attitude with the thrusters'
    (second) stream and the impulsive hits (their own stream, sim.hits.HITS_STREAM)."""
    from ..mission.timescales import utc_s_from_iso
    from .clock import ThermalClock
    from .dynamics import AttitudeSim
    from .gyros import GyroSchedule
    from .hits import scenario_hits
    from .orbit import TruthOrbit
    streams = np.random.SeedSequence(seed).spawn(8)
    orbit = TruthOrbit(scenario["orbit"], t_start, t_end,
                       utc_s_from_iso(str(scenario["mission_start_utc"])))
    clock = ThermalClock(scenario, orbit, t_start, np.random.default_rng(streams[4]), t_end)
    schedule = GyroSchedule(scenario["gyros"], t_start, t_end)
    rng = rng_thrusters if rng_thrusters is not None else np.random.default_rng(streams[1])
    attitude = AttitudeSim(scenario, orbit, clock, schedule, t_start, rng,
                           scenario_hits(scenario, streams, t_start, t_end))
    return orbit, clock, schedule, attitude


def _worker(scenario, seed, t_start, t_end, queue):
    """Run the attitude chunk after chunk into ``queue``; then its end state."""
    try:
        from concurrent.futures import ThreadPoolExecutor

        from .run import chunk_plan
        _, clock, _, attitude = attitude_world(scenario, seed, t_start, t_end)
        plan = chunk_plan(clock, scenario, t_end)

        def next_prepared():
            """The plan's next chunk (the clock extended over it) with its state-independent
            part (AttitudeSim.prepare), or None after the last."""
            step = next(plan, None)
            if step is None:
                return None
            frame_ticks, n_frames = step[0], step[1]
            return frame_ticks, n_frames, attitude.prepare(frame_ticks, n_frames)

        # the next chunk's grid, orbit, nominal attitude and torques (long arrays, numpy
        # without the lock) are made in a thread while this chunk integrates (short arrays,
        # Python-bound): the integration alone sets the worker's pace
        with ThreadPoolExecutor(1) as pool:
            ahead = pool.submit(next_prepared)
            while (item := ahead.result()) is not None:
                ahead = pool.submit(next_prepared)
                frame_ticks, n_frames, prepared = item
                queue.put(("chunk", frame_ticks, attitude.run(frame_ticks, n_frames, prepared)))
        queue.put(("end", attitude.recoveries, attitude.recovery_parity))
    except BaseException:  # noqa: BLE001 - handed to the main process, which raises it
        queue.put(("error", traceback.format_exc()))


class AttitudeWorker:
    """Stands in for ``AttitudeSim.run`` in the main process: the next chunk from the worker."""

    def __init__(self, scenario: dict, seed: int, t_start: float, t_end: float):
        ctx = multiprocessing.get_context("spawn")   # no fork of a process that may hold threads
        self.queue = ctx.Queue(AHEAD)
        self.process = ctx.Process(target=_worker, args=(scenario, seed, t_start, t_end,
                                                         self.queue), daemon=True)
        self.process.start()

    def _get(self):
        while True:   # a worker that died before it could report (killed, failed to start)
            try:
                item = self.queue.get(timeout=1.0)
                break
            except queue_module.Empty:
                if not self.process.is_alive():
                    raise RuntimeError(f"attitude worker ended (exit code "
                                       f"{self.process.exitcode}) without its chunks") from None
        if item[0] == "error":
            self.process.join()
            raise RuntimeError(f"attitude worker failed:\n{item[1]}")
        return item

    def run(self, frame_ticks: int, n_frames: int):
        kind, ticks, chunk = self._get()
        if kind != "chunk" or ticks != frame_ticks or len(chunk.frame_ticks) != n_frames:
            raise RuntimeError(f"attitude worker out of step: {kind} at {ticks}, "
                               f"expected {n_frames} frames at {frame_ticks}")
        return chunk

    def finish(self, attitude) -> None:
        """Copy the worker's end state (the recoveries the truth lists) into ``attitude``."""
        kind, recoveries, parity = self._get()
        if kind != "end":
            raise RuntimeError(f"attitude worker out of step: {kind} after the last chunk")
        attitude.recoveries, attitude.recovery_parity = recoveries, parity
        self.process.join()

    def close(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
            self.process.join()

    def __del__(self):   # a stream abandoned before its end leaves no worker behind
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
