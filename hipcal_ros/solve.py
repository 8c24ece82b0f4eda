"""``hipcal solve BAG --out DIR``: the calibration stages chained in one process directly on
a bag, no DDS, writing the same solution topics to a bag. It is the reference run (and the
no-ROS baseline): ``hipcal reprocess`` and ``--single-process`` must record the same
solution messages, field for field.

Blocks are read in the bag's log-time order and handed to every stage that consumes their
topic; what a stage emits goes to the bag and, at once, to the stages downstream; at the
end each stage, upstream first, flushes. Stages depend on data times only, never on this
order, which is why the DDS runs agree with it.
"""
from __future__ import annotations

import dataclasses
import pathlib
import sys
import time
from typing import Any, Callable

import numpy as np
import yaml

from .archive import ArchiveSource, archive_bags
from .bag import BagWriteError, BagWriter, cdr
from .checks import check_input, check_out, check_params_file
from .convert import BlockError
from .estimators.base import Stage, config_from
from .nodes.registry import SERVICE_NODES  # plain data: no rclpy
from .playback import Selection
from .topics import BY_NAME, SOLUTION_QOS


def stage_class(node: str) -> type[Stage]:
    """The stage of a calibration name (from its plugin: no rclpy) or of ``module:Class``
    naming a stage (or, importing rclpy, a node class with a ``stage_class``)."""
    from .framework.registry import calibrations, resolve
    known = calibrations()
    if node in known:
        return known[node].stage_class()
    if ":" not in node:
        raise ValueError(f"unknown calibration '{node}': one of {sorted(known)} or "
                         "module:Class")
    found = resolve(node)
    found = getattr(found, "stage_class", found)
    if not (isinstance(found, type) and issubclass(found, Stage)):
        raise ValueError(f"{node} is neither a stage nor a node with a stage_class")
    return found


def stage_classes(nodes: list[str] | None = None) -> list[type[Stage]]:
    """The stages of every registered calibration (or of ``nodes``), upstream first."""
    from .framework.registry import calibrations
    names = [n for n in nodes if n not in SERVICE_NODES] if nodes is not None \
        else list(calibrations())
    stages = [stage_class(n) for n in names]
    ordered: list[type[Stage]] = []
    produced_by = {t: s for s in stages for t in s.outputs}
    def visit(s: type[Stage], path: tuple = ()) -> None:
        if s in ordered:
            return
        if s in path:
            raise ValueError(f"stages form a cycle: {[p.name for p in path]}")
        for topic in s.inputs:
            if topic in produced_by:
                visit(produced_by[topic], path + (s,))
        ordered.append(s)
    for s in stages:
        visit(s)
    return ordered


def params_for(name: str, params_file: str | None) -> dict[str, Any]:
    """A node's parameters from a ROS params file: ``/**`` first, then its own section."""
    if not params_file:
        return {}
    doc = yaml.safe_load(pathlib.Path(params_file).read_text()) or {}
    values: dict[str, Any] = {}
    for key in ("/**", name, f"/{name}"):
        values.update((doc.get(key) or {}).get("ros__parameters", {}) or {})
    return values


def solve(bag, out, params: str | None = None, nodes: list[str] | None = None,
          progress: bool = True, log: Callable[[str], None] | None = None,
          span_ns: tuple[int | None, int | None] = (None, None),
          from_start: tuple[str, ...] = ()) -> int:
    """Run the stages on ``bag`` (a bag, or a list of bags and directories of bags: an
    archive) into the bag directory ``out``, reading only the log times in ``span_ns``
    ([start, end), None: open; the topics ``from_start`` from the archive's start); the exit
    status (0; 1: the input was damaged or a write
    failed mid-run; 2: the run could not start)."""
    log = log or (lambda m: print(f"hipcal solve: {m}", file=sys.stderr, flush=True))
    try:
        return _solve(bag, out, params, nodes, progress, log, span_ns, from_start)
    except BagWriteError as exc:
        # e.g. a disk full mid-run: the bag so far is a torn file, readable to its last
        # complete chunk; one line, no traceback
        log(f"{exc}; {out} holds what was written before it (`hipcal bag recover {out}` "
            "makes it a finished bag)")
        return 1


def _solve(bag, out, params, nodes, progress, log, span_ns=(None, None),
           from_start=()) -> int:
    out = pathlib.Path(out)
    try:
        bags = archive_bags(bag if isinstance(bag, (list, tuple)) else [bag])
    except FileNotFoundError as exc:
        log(str(exc))
        return 2
    problem = check_out(out) or next(filter(None, map(check_input, bags)), None) \
        or (check_params_file(params) if params else None)
    if problem is not None:
        log(problem)
        return 2
    try:
        classes = stage_classes(nodes)
        rejected: dict[str, int] = {}

        def reporter(stage_name: str):
            def report(reason: str, detail: str, count: int) -> None:
                key = f"{stage_name}.{reason}"
                if key not in rejected:
                    log(f"{stage_name}: rejected ({reason}): {detail}")
                rejected[key] = rejected.get(key, 0) + count
            return report
        stages = [cls(config_from(cls.Config, params_for(cls.name, params)),
                      report=reporter(cls.name)) for cls in classes]
    except (ValueError, TypeError, ImportError) as exc:
        log(str(exc))
        return 2
    consumers: dict[str, list[Stage]] = {}
    for stage in stages:
        for topic in stage.inputs:
            consumers.setdefault(topic, []).append(stage)
    try:
        # chunks of 64 kB (uncompressed): a disk full or a kill mid-run keeps all but the last
        writer = BagWriter(out, chunk_size=64 << 10)
    except OSError as exc:   # checked before start; the file system may have changed since
        log(f"cannot write {out}: {exc.strerror or exc}")
        return 2
    for stage in stages:
        for topic in stage.outputs:
            writer.add_topic(topic, BY_NAME[topic].type, [SOLUTION_QOS])

    def deliver(emitted) -> None:
        for topic, block in emitted:
            fields = {f.name: getattr(block, f.name) for f in dataclasses.fields(block)
                      if f.name != "stamp_utc_ns"}
            for name in getattr(block, "WIDTHS", {}):   # (n, width) in the block, flat in CDR
                fields[name] = np.asarray(fields[name]).reshape(-1)
            writer.write(topic, cdr.encode(BY_NAME[topic].type, stamp_ns=block.stamp_utc_ns,
                                           **fields), block.stamp_utc_ns)
            route(topic, block)

    busy_s = {stage.name: 0.0 for stage in stages}     # time in each stage (speed figures)
    blocks_in = {stage.name: 0 for stage in stages}
    samples_in = {stage.name: 0 for stage in stages}

    def route(topic: str, block) -> None:
        for stage in consumers.get(topic, []):
            t0 = time.perf_counter()
            try:
                emitted = stage.on_block(topic, block)
            except Exception as exc:  # as a node does: count, go on
                stage.reject(f"estimator_error.{type(block).__name__}",
                             f"{topic}: {type(exc).__name__}: {exc}")
                continue
            finally:
                busy_s[stage.name] += time.perf_counter() - t0
                blocks_in[stage.name] += 1
                samples_in[stage.name] += len(block)
            deliver(emitted)

    # the bag as replay sees it: older or foreign schemas mapped onto the installed types
    source = ArchiveSource(bags, Selection(sorted(consumers)),
                           on_warning=lambda text: log(f"damaged input: {text}"),
                           start_ns=span_ns[0], end_ns=span_ns[1], from_start=from_start)
    for note in source.notes:
        log(note)
    began = time.monotonic()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=source.total, desc="solve", unit="msg")
    for item in source.items():
        if bar is not None:
            bar.update()
        try:
            block = cdr.decode_block(item.type, item.data)
        except BlockError as exc:
            key = f"bad_block.{item.type.split('/')[-1]}"
            rejected[key] = rejected.get(key, 0) + 1
            log(f"rejected a block of {item.topic}: {exc}")
            continue
        route(item.topic, block)
    for stage in stages:   # upstream first, so that what a flush emits reaches downstream
        try:
            emitted = stage.on_end()
        except Exception as exc:  # as a node does (nodes/calibration.py): count it, end the
            # others and close the bag; a traceback here had left it torn (the s32 mission)
            stage.reject("estimator_error.flush", f"{type(exc).__name__}: {exc}")
            continue
        deliver(emitted)
    if bar is not None:
        bar.close()
    writer.close()
    counts = writer.counts
    log(f"{sum(counts.values())} solution message(s) in {time.monotonic() - began:.1f} s: "
        + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    for stage in stages:
        took = busy_s[stage.name]
        log(f"stage {stage.name}: {blocks_in[stage.name]} block(s), {samples_in[stage.name]} "
            f"sample(s) in {took:.2f} s ({samples_in[stage.name] / max(took, 1e-9):,.0f} "
            "samples/s)")
    for key, n in sorted(rejected.items()):
        log(f"rejected {n}: {key}")
    summary = source.damage_summary()
    if summary:
        log(f"DAMAGED INPUT: {summary}")
        return 1
    log(f"solutions in {out}")
    return 0
