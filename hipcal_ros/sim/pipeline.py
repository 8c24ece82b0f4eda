"""The attitude in a process of its own (``hipcal simulate --workers 2``), exactly as the
sequential run makes it (issue 24.3).

The attitude is the simulator's one inherently sequential heavy part: each chunk starts from
the state the previous chunk's firings left, so chunks cannot be shared out. What it needs —
the orbit, the gyro schedule, the thrusters' random stream and the impulsive hits (drawn from
their own stream; applied in ``run``, they reach the truth on each chunk's ``hits``) — is
cheap and deterministic, so a worker process builds its own copies from the seed (the same
``SeedSequence`` children as :class:`~hipcal_ros.sim.run.MissionStream`) and sends each
chunk's :class:`ChunkAttitude` ahead through a bounded queue, while the main process turns
the previous chunk into telemetry and truth. The chunk's state-independent part is split so
that the two processes cost about the same CPU a day (the slower one sets the mission's
pace): the main process walks the chunk plan (:func:`~hipcal_ros.sim.run.chunk_plan`) ahead
on a thermal clock of its own (the same seed and extensions as its run's clock) and sends
each chunk's geometry (:meth:`AttitudeSim.geometry` up to :data:`MAIN_GEOMETRY`: grid,
orbit, Sun, shadow) ``LEAD`` chunks ahead; in the worker a thread makes the rest of the
next chunk's state-independent part from it (nominal attitude, the schedule's and the
external torques) while the current one integrates. The bytes are those
of the sequential run (tests/unit/test_sim_pipeline.py); memory stays flat (at most
``AHEAD`` chunks and ``LEAD + 1`` geometries, ~7 MB each for 6 h, wait).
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


def _worker(scenario, seed, t_start, t_end, inbox, queue):
    """Run the attitude chunk after chunk into ``queue``, each from the plan step and
    geometry the main process sends through ``inbox`` (None after the last); then its end
    state and its threads' CPU."""
    try:
        import time
        from concurrent.futures import ThreadPoolExecutor

        # the clock is never extended here: the grid comes with each chunk's geometry
        _, _, _, attitude = attitude_world(scenario, seed, t_start, t_end)
        cpu = {"prepare": 0.0, "integrate": 0.0}

        def next_prepared():
            """The next chunk with its state-independent part (AttitudeSim.prepare from the
            geometry the main process made), or None after the last."""
            item = inbox.get()
            if item is None:
                return None
            t0 = time.thread_time()
            frame_ticks, n_frames, geometry = item
            prepared = attitude.prepare(frame_ticks, n_frames, geometry)
            cpu["prepare"] += time.thread_time() - t0
            return frame_ticks, n_frames, prepared

        # the rest of the next chunk's state-independent part (nominal attitude, torques:
        # long arrays, numpy without the lock) is made in a thread while this chunk
        # integrates (short arrays, Python-bound): the integration alone sets the worker's pace
        cpu_loop = time.process_time()
        with ThreadPoolExecutor(1) as pool:
            ahead = pool.submit(next_prepared)
            while (item := ahead.result()) is not None:
                ahead = pool.submit(next_prepared)
                frame_ticks, n_frames, prepared = item
                t0 = time.thread_time()
                chunk = attitude.run(frame_ticks, n_frames, prepared)
                cpu["integrate"] += time.thread_time() - t0
                queue.put(("chunk", frame_ticks, chunk))
        cpu.update(start=cpu_loop, loop=time.process_time() - cpu_loop)
        queue.put(("end", attitude.recoveries, attitude.recovery_parity, cpu))
    except BaseException:  # noqa: BLE001 - handed to the main process, which raises it
        queue.put(("error", traceback.format_exc()))


#: the stages of AttitudeSim.geometry the main process makes for the worker (grid, orbit,
#: Sun, shadow; the worker makes the nominal attitude, the schedule's torques and the
#: external torques): the split that gives the two processes about the same CPU per day.
#: With all of them in the main process ("schedule") the main process was the slower one
#: on a quiet machine (the 1 230-day run of 2026-12-18: 32 min, the main process at a full
#: core, the worker at ~70 %); this split's 6-day runs (bench/bench_simulate_workers.py)
#: took 0.87x and 0.91x the wall of that one's, paired, on the shared machine
MAIN_GEOMETRY = "sunlit"

#: chunks whose geometry the main process sends ahead of the one it waits for
LEAD = 2


class AttitudeWorker:
    """Stands in for ``AttitudeSim.run`` in the main process: the next chunk from the worker.

    The main process walks the chunk plan ahead on a clock of its own (the worker's copy
    before: the same seed, the same extensions, so the same values) and sends each chunk's
    geometry (AttitudeSim.geometry up to :data:`MAIN_GEOMETRY`) at most :data:`LEAD` chunks
    ahead of the one it waits for; the worker makes the rest of each chunk's preparation
    (AttitudeSim.prepare: the nominal attitude and the torques) and integrates."""

    def __init__(self, scenario: dict, seed: int, t_start: float, t_end: float):
        from .run import chunk_plan
        ctx = multiprocessing.get_context("spawn")   # no fork of a process that may hold threads
        self.queue = ctx.Queue(AHEAD)
        self.inbox = ctx.Queue()      # bounded by LEAD: see _feed
        self.process = ctx.Process(target=_worker, args=(scenario, seed, t_start, t_end,
                                                         self.inbox, self.queue), daemon=True)
        self.process.start()
        _, clock, _, self._ahead = attitude_world(scenario, seed, t_start, t_end)
        self._plan = chunk_plan(clock, scenario, t_end)
        self._sent = self._received = 0
        self._plan_done = False
        self.cpu: dict = {}

    def _feed(self) -> None:
        """Send the geometry of the plan's chunks up to LEAD after the next one awaited."""
        while not self._plan_done and self._sent <= self._received + LEAD:
            step = next(self._plan, None)
            if step is None:
                self._plan_done = True
                self.inbox.put(None)
                return
            frame_ticks, n_frames = step[0], step[1]
            self.inbox.put((frame_ticks, n_frames,
                            self._ahead.geometry(frame_ticks, n_frames, MAIN_GEOMETRY)))
            self._sent += 1

    def _get(self):
        self._feed()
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
        self._received += 1
        if kind != "chunk" or ticks != frame_ticks or len(chunk.frame_ticks) != n_frames:
            raise RuntimeError(f"attitude worker out of step: {kind} at {ticks}, "
                               f"expected {n_frames} frames at {frame_ticks}")
        return chunk

    def finish(self, attitude) -> None:
        """Copy the worker's end state (the recoveries the truth lists) into ``attitude``."""
        kind, *rest = self._get()
        if kind != "end":
            raise RuntimeError(f"attitude worker out of step: {kind} after the last chunk")
        attitude.recoveries, attitude.recovery_parity, self.cpu = rest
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
