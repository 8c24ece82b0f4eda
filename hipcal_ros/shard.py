"""``hipcal solve ARCHIVE --out DIR --workers N``: the archive cut by data time into shards,
each solved by ``hipcal solve`` as a task on dask.distributed, the solutions merged into one
bag (no ROS here).

Why shards can be trusted (DESIGN.md, streaming rules): a solution is a function of the data
alone, and every stage closes a window by data time and forgets what lies behind its
look-back. So a shard that reads its own span [start, end) together with ``look_back_s``
before it and ``look_ahead_s`` after it gives, for every solution whose header stamp (its
data time) lies in its own span, what the sequential run gives: the stage held the same data
when it solved it, and every revision of it that the sequential run publishes came from data
within the look-ahead. The merge takes each message from the one shard whose own span holds
its stamp. A stage without a bounded look-back (:data:`WHOLE_ARCHIVE_STAGES`) runs once over
the whole archive first; the shards read its solutions as input.

How far each stage looks (:func:`stage_reach_s`, from its configuration): a solution at data
time t uses its inputs over [t - back, t + ahead]; an input that is itself another stage's
output reaches that topic's own reach further, so the reaches add along the chain.

What checks it: each shard also reads ``cross_check_s`` (H) more on each side. Its own
solutions so have at least look-back + H; the neighbour solves the 2H around the cut with at
least the look-back alone, and the merge compares the two (:func:`cross_check`), naming
every solution that differs, field by field. ``tests/integration/test_shard.py`` compares the
merged bag with the sequential ``hipcal solve``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import shutil
import sys
import time
from typing import Any, Callable

from .archive import ArchiveSource, archive_bags
from .bag import BagReader, BagWriter
from .playback import Selection
from .topics import BY_NAME, GYRO_CALIBRATION, GYRO_DESTORAGE, OPS_EVENTS, SOLUTION_QOS

DAY_S = 86_400.0
#: differences the merge lists one by one (then per topic only)
MAX_LISTED = 20
#: an orbit, apogee to apogee, rounded up (38 343 s at the start of the observations)
ORBIT_S = 38_400.0


#: Stages whose state has no bounded look-back, run once over the whole archive before the
#: shards (whose stages read their outputs as input). The time tagging ties each station's
#: delay to the reference through every hand-over since the station's delay last changed (up
#: to ``MAX_OPEN_TIES`` of them, ``_trim_network``): a delay months old shapes today's
#: tagged times, and with 12 h of look-back 1 536 of the 2 072 tagged blocks of a 6-day run
#: differed. The shards' stages read its ``/hipcal/time/tagged`` (the clock makes
#: ``/hipcal/time/corrected`` from it in each shard, with its bridges).
WHOLE_ARCHIVE_STAGES = ("timetag",)
#: Topics every shard reads from the archive's start, not from its look-back: the operations
#: reports (months apart) say what holds until the next one (a gyro off, sun-pointing mode)
STATE_TOPICS = (OPS_EVENTS,)
#: calibrations per gyro the gyro stage keeps for the drift's wander (its ``trim``)
GYRO_HISTORY_ORBITS = 8


def _own_reach_s(name: str, c: Any) -> tuple[float, float] | None:
    """(back, ahead) of one stage over its direct inputs, s, from its config ``c``; None for a
    stage not known here (its reach must be given)."""
    if name == "orbit":
        # an apogee's period needs the one before; its OBT takes formats within obt_reach_s
        return ORBIT_S + c.obt_reach_s, c.obt_reach_s
    if name == "clock":
        # the fit window is the orbit and its widened overlap; revisions within the horizon
        return (ORBIT_S + c.max_overlap_s,
                c.max_overlap_s + c.margin_s + c.revision_horizon_s)
    if name == "gyro":
        # the rates of orbit N take the calibrations up to N - 2, and the drift's wander from
        # the GYRO_HISTORY_ORBITS latest of them (drift_walk_rate); the failing-gyro trend
        # fits trend_orbits of noise levels; the window reaches overlap_s into its neighbours
        # (with 12 h of look-back 618 of 850 rate blocks of a 6-day run differed)
        orbits = max(GYRO_HISTORY_ORBITS + 2, c.trend_orbits) + 1
        return (orbits * ORBIT_S + c.overlap_s,
                c.overlap_s + c.margin_s + c.revision_horizon_s)
    if name == "thruster":
        # a rolling window of window_orbits, its predictions from the window before; the
        # operations reports lag by up to ops_lag_s
        return ((c.window_orbits + 1) * ORBIT_S + c.ops_lag_s,
                c.ops_lag_s + c.margin_s + c.revision_horizon_s)
    if name == "torque":
        return ORBIT_S, c.margin_s + c.revision_horizon_s
    return None


def _topic_reach_s(name: str, topic: str, c: Any) -> tuple[float, float] | None:
    """(back, ahead) of one output topic of a stage where it is shorter than the stage's own
    (None: the stage's)."""
    if name == "gyro" and topic == GYRO_DESTORAGE:
        # found in the orbit's window alone (the running gyros' ramps); re-published within
        # the horizon: none of the calibrations' history or trend
        return ORBIT_S + c.overlap_s, c.overlap_s + c.margin_s + c.revision_horizon_s
    return None


#: (stage, input) pairs whose values never reach the stage's solutions: the torque reads the
#: gyro calibrations only for how far the gyro stage has got (a watermark, _add_gyro_progress)
PROGRESS_ONLY = {("torque", GYRO_CALIBRATION)}


def stage_reach_s(stages: list) -> tuple[float, float]:
    """(look-back, look-ahead) of the chained ``stages`` (instances, upstream first), s: the
    widest over their output topics of the topic's own reach plus the widest of the topics
    its stage takes values from (an input no stage of ``stages`` produces is read whole: it
    adds nothing)."""
    reach: dict[str, tuple[float, float]] = {}
    for s in stages:
        own = _own_reach_s(s.name, s.config)
        if own is None:
            raise ValueError(f"stage {s.name}: its look-back is not known; give "
                             "--look-back-h and --look-ahead-h")
        up = [reach[t] for t in s.inputs if t in reach and (s.name, t) not in PROGRESS_ONLY]
        back_up = max([u[0] for u in up], default=0.0)
        ahead_up = max([u[1] for u in up], default=0.0)
        for topic in s.outputs:
            mine = _topic_reach_s(s.name, topic, s.config) or own
            reach[topic] = (mine[0] + back_up, mine[1] + ahead_up)
    return (max([r[0] for r in reach.values()], default=0.0),
            max([r[1] for r in reach.values()], default=0.0))


@dataclasses.dataclass(frozen=True)
class Shard:
    """Shard ``index``: its solutions are those stamped in [own_start_ns, own_end_ns) (None:
    open, the first's start and the last's end); it reads [read_start_ns, read_end_ns)."""

    index: int
    own_start_ns: int | None
    own_end_ns: int | None
    read_start_ns: int | None
    read_end_ns: int | None

    def owns(self, stamp_ns: int) -> bool:
        return ((self.own_start_ns is None or stamp_ns >= self.own_start_ns)
                and (self.own_end_ns is None or stamp_ns < self.own_end_ns))


def plan(first_ns: int, last_ns: int, shard_s: float, look_back_s: float,
         look_ahead_s: float, cross_check_s: float) -> list[Shard]:
    """Shards of ``shard_s`` of data time from ``first_ns`` (the last one takes the rest; a
    remainder under a tenth of a shard joins the one before)."""
    span_s = (last_ns - first_ns) / 1e9
    n = max(1, math.floor(span_s / shard_s + 0.9))
    step = int(shard_s * 1e9)
    back = int((look_back_s + cross_check_s) * 1e9)
    ahead = int((look_ahead_s + cross_check_s) * 1e9)
    shards = []
    for k in range(n):
        lo = None if k == 0 else first_ns + k * step
        hi = None if k == n - 1 else first_ns + (k + 1) * step
        shards.append(Shard(k, lo, hi, None if lo is None or lo - back <= first_ns else lo - back,
                            None if hi is None or hi + ahead > last_ns else hi + ahead))
    return shards


@dataclasses.dataclass
class ShardResult:
    """What a task returns: its exit status and log; its solutions are in its bag."""

    index: int
    status: int
    log: list[str]
    seconds: float


def run_shard(bags: list[str], shard: Shard | None, params: str | None,
              nodes: list[str] | None, bag: str) -> ShardResult:
    """A task (on a dask worker): ``hipcal solve`` of ``nodes`` over the shard's read range
    (``shard`` None: the whole archive) into the bag directory ``bag``, replaced if a failed
    try left one. The solutions stay on disk, so the client merges them as a stream, not from
    memory."""
    import os
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from .solve import solve
    lines: list[str] = []
    began = time.monotonic()
    shutil.rmtree(bag, ignore_errors=True)
    span = (None, None) if shard is None else (shard.read_start_ns, shard.read_end_ns)
    status = solve(bags, bag, params=params, nodes=nodes, progress=False, log=lines.append,
                   span_ns=span, from_start=STATE_TOPICS)
    return ShardResult(-1 if shard is None else shard.index, status, lines,
                       time.monotonic() - began)


Message = tuple[str, str, int, bytes]   # topic, type, log time ns, CDR bytes


def bag_messages(bag, start_ns: int | None = None, end_ns: int | None = None) -> list[Message]:
    """The messages of ``bag`` (over [start_ns, end_ns) of log time) as the merge compares
    them, in the order the bag holds them."""
    return [(m.topic, m.type, m.log_time_ns, bytes(m.data))
            for m in BagReader(bag).messages(start_ns=start_ns, end_ns=end_ns)]


# -- the merge ------------------------------------------------------------------------------
def _orbit_of(msg: Any) -> str:
    for name in ("orbit", "last_orbit", "calibration_orbit"):
        if hasattr(msg, name):
            return f"orbit {getattr(msg, name)}"
    return "no orbit field"


def differing_fields(type_name: str, a: bytes, b: bytes) -> list[str]:
    """The fields of two CDR messages of ``type_name`` that differ (their names)."""
    from .bag import cdr
    from .convert import message_class
    cls = message_class(type_name)
    ma, mb = cdr.decode(type_name, a, cls), cdr.decode(type_name, b, cls)
    out = []
    for name in ma.get_fields_and_field_types():
        va, vb = getattr(ma, name), getattr(mb, name)
        try:
            same = bool(va == vb) if not hasattr(va, "__len__") or isinstance(va, str) \
                else list(va) == list(vb)
        except (TypeError, ValueError):
            same = repr(va) == repr(vb)
        if not same:
            out.append(name)
    return out


def describe(type_name: str, data: bytes) -> str:
    from .bag import cdr
    from .convert import message_class
    return _orbit_of(cdr.decode(type_name, data, message_class(type_name)))


#: fields that tell apart the messages of one topic and stamp (an orbit's per-gyro
#: calibrations, a station's delays, a solution and its revisions), in this order
KEY_FIELDS = ("orbit", "last_orbit", "calibration_orbit", "gyro_id", "station", "revision")


def message_key(type_name: str, data: bytes) -> str:
    """What names one message among those of its topic and stamp: its :data:`KEY_FIELDS`
    (e.g. ``orbit 1316 gyro_id 2 revision 0``)."""
    from .bag import cdr
    from .convert import message_class
    msg = cdr.decode(type_name, data, message_class(type_name))
    return " ".join(f"{name} {getattr(msg, name)}" for name in KEY_FIELDS
                    if hasattr(msg, name)) or "(no key field)"


@dataclasses.dataclass(frozen=True)
class Difference:
    """One solution (topic, header stamp) that two runs do not give alike."""

    topic: str
    stamp_ns: int
    orbit: str          # "orbit N" from the message's orbit field, if it has one
    text: str

    def __str__(self) -> str:
        when = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(self.stamp_ns // 10**9))
        return f"{self.topic} at {when}.{self.stamp_ns % 10**9:09d} ({self.orbit}): {self.text}"


def compare_messages(a: list[Message], b: list[Message], a_name: str, b_name: str,
                     within: Callable[[int], bool] = lambda t: True) -> list[Difference]:
    """Every solution of ``a`` and ``b`` (messages as :func:`bag_messages` gives them) with a
    stamp ``within`` compared: per topic and header stamp (its data time) the messages in the
    order each run wrote them, field for field. A stamp whose messages are the same in both,
    byte for byte, but in another order is one difference that says so and lists each run's
    order by :func:`message_key` (a reader taking the last message of a key as the latest
    would take another one)."""
    def group(msgs):
        out: dict[tuple[str, int], list[tuple[str, bytes]]] = {}
        for topic, type_name, stamp, data in msgs:
            if within(stamp):
                out.setdefault((topic, stamp), []).append((type_name, data))
        return out
    ga, gb = group(a), group(b)
    found = []
    for key in sorted(set(ga) | set(gb)):
        topic, stamp = key
        xa, xb = ga.get(key, []), gb.get(key, [])
        if len(xa) != len(xb):
            found.append(Difference(topic, stamp, describe(*(xa or xb)[0]),
                                    f"{len(xa)} message(s) in {a_name}, {len(xb)} in {b_name}"))
            continue
        if xa != xb and sorted(xa) == sorted(xb):
            def order(x):
                return "; ".join(message_key(t, d) for t, d in x)
            found.append(Difference(
                topic, stamp, describe(*xa[0]),
                f"the same {len(xa)} messages in another order: {a_name} {order(xa)}, "
                f"{b_name} {order(xb)}"))
            continue
        for k, ((ta, da), (_, db)) in enumerate(zip(xa, xb)):
            if da != db:
                fields = differing_fields(ta, da, db)
                found.append(Difference(
                    topic, stamp, describe(ta, da),
                    f"message {k + 1} of {len(xa)}: {a_name} and {b_name} differ in "
                    f"{', '.join(fields) or 'their bytes'}"))
    return found


def summary(differences: list[Difference]) -> list[str]:
    """One line per topic: how many of its solutions differ, and in which orbits."""
    by_topic: dict[str, list[Difference]] = {}
    for d in differences:
        by_topic.setdefault(d.topic, []).append(d)
    return [f"{topic}: {len(ds)} solution(s) differ, in "
            + ", ".join(sorted({d.orbit for d in ds})) for topic, ds in sorted(by_topic.items())]


def merge(run: "_Run", out: pathlib.Path) -> tuple[list[Difference], dict[str, int]]:
    """Write the bag ``out`` from the tasks' bags, read as streams: every solution of the
    whole-archive stages, then each shard's that it owns (by stamp), in shard order, each in
    the order its shard wrote them. Returns the cross-check's differences and the counts.

    The order within one topic and stamp: a bag reads by log time and one stamp's messages
    in the order they were written (:meth:`BagReader.messages`), so the sequential bag reads
    in its stages' emission order, a shard's bag in the shard's, and the merged bag in what
    it copies; the merge adds no order of its own (bags whose chunks are cut elsewhere read
    alike). A stamp whose messages a shard emitted in another order than its neighbour is a
    difference :func:`compare_messages` names as such."""
    sources = ([run.whole_bag] if run.whole else []) + [run.shard_bag(s) for s in run.shards]
    readers = [BagReader(b) for b in sources if run.sharded or b == run.whole_bag]
    writer = BagWriter(out, chunk_size=64 << 10)
    types = {t.name: t.type for r in readers for t in r.topics.values()}
    for topic in sorted(types):
        writer.add_topic(topic, types[topic], [SOLUTION_QOS] if topic in BY_NAME else [])
    if run.whole:
        for m in readers[0].messages():
            writer.write(m.topic, m.data, m.log_time_ns)
    if run.sharded:
        for shard, reader in zip(run.shards, readers[len(readers) - len(run.shards):]):
            for m in reader.messages(start_ns=shard.own_start_ns, end_ns=shard.own_end_ns):
                writer.write(m.topic, m.data, m.log_time_ns)
    differences = cross_check(run) if run.sharded else []
    plan_info = dict(run.plan_info, cross_check_differences=len(differences))
    writer.custom_data["hipcal_shard_plan"] = json.dumps(plan_info, sort_keys=True)
    writer.close()
    return differences, writer.counts


def cross_check(run: "_Run") -> list[Difference]:
    """The solutions within the cross-check span of each cut that the two neighbours give
    apart (read from their bags over that span only)."""
    check_ns = int(run.plan_info["cross_check_s"] * 1e9)
    differences: list[Difference] = []
    for left, right in zip(run.shards, run.shards[1:]):
        assert right.own_start_ns is not None
        lo, hi = right.own_start_ns - check_ns, right.own_start_ns + check_ns
        differences += compare_messages(
            bag_messages(run.shard_bag(left), lo, hi), bag_messages(run.shard_bag(right), lo, hi),
            f"shard {left.index}", f"shard {right.index}")
    return differences


# -- the run --------------------------------------------------------------------------------
MIN_SHARD_DAYS = 2.0    # the default shards' least span: shorter ones mostly re-read overlap


def default_shard_days(span_days: float, workers: int) -> float:
    """The shards' span when the user gives none: the archive over the workers, so that each
    worker takes one shard and the overlap is paid as few times as possible, but at least
    :data:`MIN_SHARD_DAYS`."""
    return max(MIN_SHARD_DAYS, span_days / max(int(workers), 1))


def solve_sharded(archive: list[str], out, workers: int = 2, scheduler: str | None = None,
                  shard_days: float | None = None, look_back_h: float | None = None,
                  look_ahead_h: float | None = None, cross_check_h: float = 12.0,
                  params: str | None = None, nodes: list[str] | None = None,
                  progress: bool = True, retries: int = 2,
                  task: Callable[..., ShardResult] = run_shard,
                  log: Callable[[str], None] | None = None) -> int:
    """Solve ``archive`` in shards on dask.distributed (a LocalCluster of ``workers``
    processes, or the cluster at ``scheduler``) into the bag ``out``. The stages of
    :data:`WHOLE_ARCHIVE_STAGES` run first, as one task over the whole archive, into
    ``<out>.work/whole``, the shards into ``<out>.work/shard_NNN`` (beside ``out``, removed at
    the end: with a remote cluster it must be on a file system every worker sees, as the
    archive); the shards read the whole-archive bag with the archive. Exit
    status as :func:`hipcal_ros.solve.solve`; 1 also when a task failed after ``retries``
    retries or the cross-check found a difference. ``shard_days`` None: the archive's span
    over ``workers`` (at least :data:`MIN_SHARD_DAYS`), as few shards as keep every worker
    busy, since each pays the stages' look-back and look-ahead again."""
    log = log or (lambda m: print(f"hipcal solve: {m}", file=sys.stderr, flush=True))
    out = pathlib.Path(out)
    run = _prepare(archive, out, shard_days, look_back_h, look_ahead_h, cross_check_h, params,
                   nodes, log, workers)
    if isinstance(run, int):
        return run
    began = time.monotonic()
    try:
        run.work_dir.mkdir(parents=True)
        with _Cluster(workers, scheduler) as client:
            results = _execute(client, run, params, retries, task, progress, log)
        if isinstance(results, int):
            return results
        return _finish(run, results, out, cross_check_h, began, log)
    finally:
        shutil.rmtree(run.work_dir, ignore_errors=True)


@dataclasses.dataclass
class _Run:
    bags: list[str]
    whole: list[str]          # stages run over the whole archive
    sharded: list[str]        # stages run in shards
    work_dir: pathlib.Path    # the tasks' bags
    shards: list[Shard]
    plan_info: dict

    @property
    def whole_bag(self) -> str:
        return str(self.work_dir / "whole")

    def shard_bag(self, shard: Shard) -> str:
        return str(self.work_dir / f"shard_{shard.index:03d}")


def _prepare(archive, out: pathlib.Path, shard_days, look_back_h, look_ahead_h,
             cross_check_h, params, nodes, log, workers: int = 2) -> _Run | int:
    """The plan of a run, or the exit status (2) of one that cannot start, logged."""
    from .checks import check_input, check_out, check_params_file
    from .estimators.base import config_from
    from .solve import params_for, stage_classes
    work_dir = out.with_name(out.name + ".work")
    try:
        bags = [str(b) for b in archive_bags(archive)]
        stages = [cls(config_from(cls.Config, params_for(cls.name, params)))
                  for cls in stage_classes(nodes)]
        sharded = [s for s in stages if s.name not in WHOLE_ARCHIVE_STAGES]
        back_s, ahead_s = (stage_reach_s(sharded) if None in (look_back_h, look_ahead_h)
                           else (0.0, 0.0))
    except (FileNotFoundError, ValueError, TypeError, ImportError) as exc:
        log(str(exc))
        return 2
    problem = check_out(out) or next(filter(None, map(check_input, bags)), None) \
        or (check_params_file(params) if params else None) \
        or (f"{work_dir} exists (a run's scratch bags): remove it" if work_dir.exists()
            else None)
    if problem is not None:
        log(problem)
        return 2
    back_s = back_s if look_back_h is None else look_back_h * 3600.0
    ahead_s = ahead_s if look_ahead_h is None else look_ahead_h * 3600.0
    consumed = sorted({t for s in stages for t in s.inputs})
    first_ns, last_ns = ArchiveSource(bags, Selection(consumed)).bounds()
    if shard_days is None:
        shard_days = default_shard_days((last_ns + 1 - first_ns) / 86400e9, workers)
    shards = plan(first_ns, last_ns + 1, shard_days * DAY_S, back_s, ahead_s,
                  cross_check_h * 3600.0)
    whole = [s.name for s in stages if s.name in WHOLE_ARCHIVE_STAGES]
    names = [s.name for s in sharded]
    plan_info = {"archive": bags, "shard_s": shard_days * DAY_S, "look_back_s": back_s,
                 "look_ahead_s": ahead_s, "cross_check_s": cross_check_h * 3600.0,
                 "whole_archive_stages": whole, "sharded_stages": names,
                 "shards": [dataclasses.asdict(s) for s in shards]}
    log(f"{len(bags)} bag(s), {(last_ns - first_ns) / 86400e9:.2f} days"
        + (f"; {', '.join(whole)} over the whole archive first" if whole else "")
        + f"; {', '.join(names)} in {len(shards)} shard(s) of {shard_days:g} days, each "
        f"reading {back_s / 3600:.1f} h before and {ahead_s / 3600:.1f} h after its own span, "
        f"and {cross_check_h:g} h more each side to cross-check its neighbours")
    whole_reads = sum(s.read_start_ns is None and s.read_end_ns is None for s in shards)
    if len(shards) > 1 and whole_reads == len(shards):
        log("every shard reads the whole archive (the reach is longer than it): no faster than "
            "the sequential run; shards pay off on archives many times the reach")
    return _Run(bags, whole, names, work_dir, shards, plan_info)


def _execute(client, run: _Run, params, retries, task, progress,
             log) -> dict[int, ShardResult] | int:
    """The whole-archive task, then the shards: their results (index -1: the whole-archive
    task), or the exit status of a run that failed (logged)."""
    results: dict[int, ShardResult] = {}
    if run.whole:
        done, failed = _run_tasks(client, [(-1, (run.bags, None, params, run.whole,
                                                 run.whole_bag))],
                                  task, retries, progress, "whole archive", log)
        if failed or done[-1].status:
            for line in done[-1].log if not failed else []:
                log(f"whole archive: {line}")
            log(f"the whole-archive task ({', '.join(run.whole)}) failed: no merged bag")
            return 1 if failed or done[-1].status == 1 else 2
        results[-1] = done[-1]
    inputs = run.bags + ([run.whole_bag] if run.whole else [])
    if run.sharded:
        done, failed = _run_tasks(client, [(sh.index, (inputs, sh, params, run.sharded,
                                                       run.shard_bag(sh)))
                                           for sh in run.shards],
                                  task, retries, progress, "shards", log)
        if failed:
            log(f"shard(s) {', '.join(map(str, failed))} failed after {retries} retries: no "
                "merged bag")
            return 1
        results.update(done)
    return results


def _finish(run: _Run, results: dict[int, ShardResult], out: pathlib.Path, cross_check_h,
            began: float, log) -> int:
    """Merge, log what each task did and what the cross-check found; the exit status."""
    status = max(r.status for r in results.values())
    for r in sorted(results.values(), key=lambda r: r.index):
        # a failed shard's whole log; else its summary line (what it solved, how fast)
        for line in r.log if r.status else [x for x in r.log if " solution message(s) in " in x]:
            log(f"{'whole archive' if r.index < 0 else f'shard {r.index}'} "
                f"({r.seconds:.1f} s): {line}")
    if status == 2:
        return 2
    differences, counts = merge(run, out)
    log(f"{sum(counts.values())} solution message(s) merged in "
        f"{time.monotonic() - began:.1f} s: "
        + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    for d in differences[:MAX_LISTED]:
        log(f"cross-check: {d}")
    if len(differences) > MAX_LISTED:
        log(f"cross-check: ... and {len(differences) - MAX_LISTED} more")
    for line in summary(differences):
        log(f"cross-check: {line}")
    if differences:
        log(f"cross-check: {len(differences)} solution(s) differ between neighbouring shards "
            "(the look-back or look-ahead does not cover a stage's memory there)")
        status = max(status, 1)
    elif len(run.shards) > 1 and cross_check_h > 0:
        log(f"cross-check: every solution within {cross_check_h:g} h of each cut the same "
            "in both neighbours")
    log(f"solutions in {out}")
    return status


class _Cluster:
    """A dask client: of the cluster at ``scheduler``, or of a LocalCluster of ``workers``
    processes started (and closed) here."""

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.scheduler = workers, scheduler
        self.cluster: Any = None
        self.client: Any = None

    def __enter__(self):
        from distributed import Client, LocalCluster
        if self.scheduler:
            self.client = Client(self.scheduler)
        else:
            # processes, one thread each: the stages hold the GIL
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None,
                                        silence_logs=40)
            self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _run_tasks(client, jobs: list[tuple[int, tuple]], task, retries: int, progress: bool,
               desc: str, log) -> tuple[dict[int, ShardResult], list[int]]:
    """Each job (index, args) a task; one that raised (or whose worker died) is submitted
    again, up to ``retries`` times, and reported each time. Returns the results by index and
    the indices that failed every try."""
    from distributed import as_completed
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(jobs), desc=desc, unit="task")
    results: dict[int, ShardResult] = {}
    failed: list[int] = []
    tries = {index: 0 for index, _ in jobs}
    args = dict(jobs)
    by_key = {}
    try:
        # pure=False: a retry is a new task, not the failed one remembered
        futures = [client.submit(task, *a, pure=False) for _, a in jobs]
        by_key = {f.key: index for f, (index, _) in zip(futures, jobs)}
        pending = as_completed(futures)
        for f in pending:
            index = by_key[f.key]
            name = "whole-archive task" if index < 0 else f"shard {index}"
            if f.status == "finished":
                results[index] = f.result()
                if bar is not None:
                    bar.update()
                continue
            exc = f.exception()
            tries[index] += 1
            if tries[index] > retries:
                log(f"{name} failed ({type(exc).__name__}: {exc}); no retry left")
                failed.append(index)
                continue
            log(f"{name} failed ({type(exc).__name__}: {exc}); retry {tries[index]} of "
                f"{retries}")
            g = client.submit(task, *args[index], pure=False)
            by_key[g.key] = index
            pending.add(g)
    finally:
        if bar is not None:
            bar.close()
    return results, sorted(failed)
