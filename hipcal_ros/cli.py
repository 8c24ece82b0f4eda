"""The ``hipcal`` command."""
from __future__ import annotations

import argparse
import sys

from . import __version__


def _print_warning(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr, flush=True)


def _final_summary(command: str, warnings: list[str], damage: str | None) -> None:
    """Repeat the notes about damaged input at the end, where a user looks first."""
    if not warnings:
        return
    print(f"hipcal {command}: {len(warnings)} warning(s) about the input:", file=sys.stderr)
    for text in warnings:
        print(f"  - {text}", file=sys.stderr)
    if damage:
        print(f"hipcal {command}: DAMAGED INPUT: {damage}", file=sys.stderr)
    sys.stderr.flush()


def _cmd_bag_info(args) -> int:
    """Topics, types, counts and QoS; every chunk is read once so that damage is found.
    Exit 0, 1 when data was lost (damaged chunks skipped, a truncated file), 2 when the
    path is not a bag."""
    from .bag import BagReader, BagReadError
    try:
        reader = BagReader(args.path, on_warning=_print_warning)
        skipped = reader.verify() if getattr(args, "check", True) else []
    except BagReadError as exc:
        print(f"hipcal bag info: {exc}", file=sys.stderr)
        return 2
    print(f"bag:       {reader.path}")
    print(f"files:     {', '.join(f.name for f in reader.files)}")
    print(f"complete:  {'yes' if reader.complete else 'NO (writer did not finish)'}")
    # indexed files count every message of the summary; scanned (torn) files only the
    # readable ones
    lost = sum(c.message_count or 0 for c in skipped if c.file not in reader.torn_files)
    print(f"messages:  {reader.message_count}"
          + (f" ({lost} of them in damaged chunks, not readable)" if lost else ""))
    if skipped:
        print(f"damaged:   {len(skipped)} chunk(s) skipped")
    width = max((len(t) for t in reader.topics), default=0)
    for info in sorted(reader.topics.values(), key=lambda t: t.name):
        qos = info.qos[0] if info.qos else {}
        qos_text = f"{qos.get('reliability', '?')}/{qos.get('durability', '?')}" if qos else "-"
        print(f"  {info.name:<{width}}  {info.type:<40} {info.message_count:>8}  {qos_text}")
    sys.stdout.flush()
    _final_summary("bag info", reader.warnings, reader.damage_summary())
    # a truncated file has lost its last chunk as surely as a CRC failure loses one
    return 1 if skipped or reader.torn_files else 0


def _cmd_bag_split(args) -> int:
    """Exit 0, 2 when the input is not a bag or a part cannot be written."""
    from .archive import split_bag
    from .bag import BagReadError
    try:
        parts = split_bag(args.path, args.out, args.days)
    except (BagReadError, OSError) as exc:
        print(f"hipcal bag split: {exc}", file=sys.stderr)
        return 2
    print(f"{len(parts)} bag(s) in {args.out}")
    return 0


def _cmd_bag_recover(args) -> int:
    """Exit 0 when the input was whole, 1 when data was lost (damaged chunks skipped, a
    truncated file's last chunk), 2 when nothing could be recovered; every readable message
    is copied either way."""
    from .bag import BagReadError, recover
    try:
        out, count, warnings, reader = recover(args.path, args.out, on_warning=_print_warning,
                                               with_reader=True)
    except (BagReadError, OSError) as exc:   # OSError: --out unusable, or a write failed
        print(f"hipcal bag recover: {exc}", file=sys.stderr)
        return 2
    print(f"recovered {count} message(s) into {out}")
    sys.stdout.flush()
    _final_summary("bag recover", warnings, reader.damage_summary())
    return 1 if reader.damaged else 0


def _check_days(command: str, days: float) -> bool:
    """A simulated span must be a positive, finite number of days (one line when not)."""
    import math
    if not (math.isfinite(days) and days > 0):
        print(f"hipcal {command}: --days must be a positive number of days, not {days:g}",
              file=sys.stderr)
        return False
    return True


def _cmd_simulate(args) -> int:
    import json
    import os
    import pathlib
    # one BLAS thread unless the user set it (before numpy loads OpenBLAS), as solve has: the
    # reconstructed attitude's last bits differ on a second thread, and the same seed must
    # give the same bytes however many cores the machine has (the attitude worker inherits it)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    from .sim.run import simulate
    if not _check_days("simulate", args.days):
        return 2
    out = pathlib.Path(args.out)
    if (out / "raw").exists() and any((out / "raw").iterdir()):
        print(f"hipcal simulate: {out / 'raw'} exists; choose another --out", file=sys.stderr)
        return 2
    try:
        summary = simulate(out, args.days, args.seed, start=args.start,
                           scenario_path=args.scenario, progress=not args.quiet,
                           workers=args.workers, chunk_days=args.chunk_days)
    except (KeyError, ValueError, FileNotFoundError) as exc:
        print(f"hipcal simulate: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


#: What `hipcal demo --out DIR` writes into DIR; a rerun replaces these and nothing else.
DEMO_OUTPUTS = ("raw", "truth", "solutions", "report")
DEMO_MARKER = ".hipcal-demo"


def _clear_demo_output(out) -> None:
    """Make ``out`` ready for a demo run: an absent or empty directory is used as it is; a
    previous demo output (only the demo's own entries in it) loses those entries; anything
    else is refused with FileExistsError, so that a demo never deletes a user's files."""
    import shutil
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} is a file, not a directory")
    if not out.exists():
        return
    entries = {p.name for p in out.iterdir()}
    foreign = sorted(entries - set(DEMO_OUTPUTS) - {DEMO_MARKER})
    if foreign:
        raise FileExistsError(
            f"--out {out} is not empty and not a previous demo output (it holds "
            f"{', '.join(foreign[:5])}{', ...' if len(foreign) > 5 else ''}); "
            "choose an empty or new directory")
    for name in DEMO_OUTPUTS:
        target = out / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif target.exists() or target.is_symlink():
            target.unlink()


def _cmd_demo(args) -> int:
    """The main job on the built-in simulated mission: simulate, then summarise."""
    import csv
    import pathlib

    from .sim.run import simulate
    out = pathlib.Path(args.out)
    if not _check_days("demo", args.days):
        return 2
    try:
        _clear_demo_output(out)
    except (FileExistsError, NotADirectoryError) as exc:
        print(f"hipcal demo: {exc}", file=sys.stderr)
        return 2
    print(f"hipcal demo: simulating {args.days:g} days (seed {args.seed}) into {out}")
    out.mkdir(parents=True, exist_ok=True)
    (out / DEMO_MARKER).write_text("written by hipcal demo; a rerun replaces "
                                   f"{', '.join(DEMO_OUTPUTS)} here\n")
    summary = simulate(out, args.days, args.seed, progress=True)
    _cmd_bag_info(argparse.Namespace(path=out / "raw"))
    with open(out / "truth" / "orbits.csv") as f:
        orbits = list(csv.DictReader(f))
    print(f"\ntruth ({out / 'truth'}):")
    for o in orbits:
        rate = (float(o["clock_rate_max"]) - float(o["clock_rate_min"]))
        print(f"  orbit {o['orbit']}: period {float(o['period_s']):9.2f} s, perigee "
              f"{float(o['perigee_height_m']) / 1e3:6.1f} km, eclipse "
              f"{float(o['eclipse_s']) / 60:5.1f} min, E_x {float(o['exposure_factor']):.4f}, "
              f"clock rate range {rate:.2e}")
    print(f"  {summary['firings']} thruster firings, {summary['passes']} station passes, "
          f"{summary['lockins']} lock-in error(s)")
    from .reprocess import calibration_nodes, reprocess
    print(f"\nhipcal demo: reprocessing {out / 'raw'} through "
          f"{', '.join(calibration_nodes()) or 'the replay and recorder (no calibration node yet)'}")
    code = reprocess(out / "raw", out / "solutions", record_raw=not calibration_nodes(),
                     progress=True)
    if code == 0:
        _cmd_bag_info(argparse.Namespace(path=out / "solutions"))
        from .accuracy import evaluate
        lines, _ = evaluate(out / "solutions", out / "truth")
        print(f"\naccuracy against the simulator's truth ({out / 'truth'}):")
        print("\n".join(f"  {line}" for line in lines))
        from .report.build import build_report, describe
        from .report.data import ReportInputError
        try:
            report = build_report(out / "solutions", out / "report", truth_dir=out / "truth",
                                  raw_bag=out / "raw", progress=True)
            print("\nhipcal demo: " + "\n".join(describe(report)))
        except ReportInputError as exc:
            print(f"\nhipcal demo: no report: {exc}")
    return code


def _seconds(text: str) -> float:
    """A duration option: a number of seconds >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 0 s")
    return value


def _dds_options(parser: argparse.ArgumentParser) -> None:
    """--discovery and --interface: where a run's DDS discovers and talks (rosenv)."""
    parser.add_argument("--discovery", choices=("localhost", "subnet", "off"),
                        help="DDS discovery range of every node (ROS_AUTOMATIC_DISCOVERY_RANGE;"
                        " default: localhost, subnet with --interface): subnet for nodes on "
                        "several hosts")
    parser.add_argument("--interface", action="append", metavar="ADDR",
                        help="IPv4 address of this host's interface that DDS may use, and no "
                        "other (repeatable; HIPCAL_DDS_INTERFACES): a UDPv4 transport bound to "
                        "it, no shared memory")


def _apply_dds_options(args) -> None:
    """The options as the environment every node of the run inherits."""
    import os

    from . import rosenv
    if args.discovery:
        os.environ[rosenv.DISCOVERY_VAR] = args.discovery.upper()
    if args.interface:
        os.environ[rosenv.INTERFACES_VAR] = ",".join(args.interface)


def _cmd_reprocess(args) -> int:
    from .reprocess import reprocess  # it checks the bag before any node starts
    _apply_dds_options(args)
    return reprocess(args.bag, args.out, params=args.params, single_process=args.single_process,
                     record_raw=args.record_raw, nodes=args.node or None,
                     progress=not args.quiet, linger_s=args.linger, rate=args.rate,
                     clock_hz=args.clock, kill_after_s=args.kill_after, part=args.part,
                     peer_timeout_s=args.peer_timeout, loops=args.loop,
                     loop_for_s=args.loop_for)


def _cmd_solve(args) -> int:
    import os
    # one BLAS thread unless the user set it (before numpy loads OpenBLAS): the stages'
    # matrices have tens of columns, where a second thread only spins against the first
    # (2-day bag: 18 % less CPU for the whole solve); the node processes have one too
    # (rosenv.child_env), and a second thread rounds some last bits otherwise (the clock's
    # covariance), so solve, reprocess and the tests give the same bits
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if args.workers is not None or args.scheduler:
        from .shard import solve_sharded
        return solve_sharded(args.bag, args.out, workers=args.workers or 2,
                             scheduler=args.scheduler, shard_days=args.shard_days,
                             look_back_h=args.look_back_h, look_ahead_h=args.look_ahead_h,
                             cross_check_h=args.cross_check_h, params=args.params,
                             nodes=args.node or None, progress=not args.quiet)
    from .solve import solve
    return solve(args.bag, args.out, params=args.params, nodes=args.node or None,
                 progress=not args.quiet)


def _cmd_report(args) -> int:
    """Figures, tables, summary.md and index.html of a solutions bag; exit 2 on bad input."""
    from .report.build import build_report, describe
    from .report.data import ReportInputError
    try:
        result = build_report(args.bag, args.out, truth_dir=args.truth, raw_bag=args.raw,
                              progress=not args.quiet)
    except ReportInputError as exc:
        print(f"hipcal report: {exc}", file=sys.stderr)
        return 2
    print("\n".join(describe(result)))
    for text in result.warnings:
        _print_warning(text)
    return 0


def _cmd_launch(args) -> int:
    from .launch import run_launch
    _apply_dds_options(args)
    try:
        return run_launch(args.file, sigterm_timeout=args.sigterm_timeout,
                          sigkill_timeout=args.sigkill_timeout)
    except (ValueError, FileNotFoundError) as exc:
        print(f"hipcal launch: {exc}", file=sys.stderr)
        return 2


def _cmd_monitor(args) -> int:
    timeout = args.timeout if args.timeout is not None else (30.0 if args.once else 0.0)
    try:
        from .monitor.node import run_monitor  # imports rclpy: Ctrl-C may come meanwhile
        return run_monitor(once=args.once, timeout_s=timeout, foxglove=args.foxglove,
                           port=args.port, width=args.width)
    except KeyboardInterrupt:   # before the monitor's own handler is installed
        return 130
    except OSError as exc:      # e.g. the Foxglove port is taken
        print(f"hipcal monitor: {exc}", file=sys.stderr)
        return 2


def _cmd_params(args) -> int:
    """Print a node's params file, or write/check the shipped ones (exit 1: one differs)."""
    import pathlib

    from .framework.params import render
    from .framework.registry import calibrations
    from .nodes.registry import NODES
    config = pathlib.Path(__file__).with_name("config")
    names = args.node or sorted(NODES)
    unknown = [n for n in names if n not in NODES]
    if unknown:
        print(f"hipcal params: unknown node '{unknown[0]}': one of {sorted(NODES)}",
              file=sys.stderr)
        return 2
    from .nodes.launcher import node_class
    from .nodes.params import declared_params
    plugins = calibrations()
    stale: list[str] = []
    for name in names:
        params, title = declared_params(node_class(name))
        text = render(name, params, title)
        path = config / (plugins[name].params if name in plugins else f"{name}.yaml")
        if args.write:
            path.write_text(text)
            print(f"wrote {path}")
        elif args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
        else:
            sys.stdout.write(text)
    if not args.node:    # every node: the launch file written from the registry too
        from .launch import REPROCESS_LAUNCH, reprocess_launch_text
        text = reprocess_launch_text()
        if args.write:
            REPROCESS_LAUNCH.write_text(text)
            print(f"wrote {REPROCESS_LAUNCH}")
        elif args.check and (not REPROCESS_LAUNCH.is_file()
                             or REPROCESS_LAUNCH.read_text() != text):
            stale.append(str(REPROCESS_LAUNCH))
    for stale_path in stale:
        print(f"hipcal params: {stale_path} is not what `hipcal params` writes (run `hipcal params "
              "--write`)", file=sys.stderr)
    return 1 if stale else 0


def _cmd_export_sclk(args) -> int:
    """Clock solutions of a bag -> NAIF SPICE SCLK kernel (type 1). Exit 0; 1 when the
    kernel was written but messages were refused or chunks damaged; 2 when nothing could be
    written (no bag, no ClockSolution, a bad option, a kernel too large)."""
    import math

    from .bag import BagReadError
    from .sclk import SclkError, export_sclk
    name = "hipcal export-sclk"
    clock_id = args.spacecraft_id if args.id is None else args.id
    orbits = None
    try:
        if args.orbits:
            first, _, last = args.orbits.partition(":")
            orbits = (int(first), int(last or first))
    except ValueError:
        print(f"{name}: --orbits must be FIRST:LAST (orbit numbers), not {args.orbits!r}",
              file=sys.stderr)
        return 2
    if clock_id >= 0 or args.spacecraft_id >= 0 or not math.isfinite(args.max_error_us):
        print(f"{name}: --id and --spacecraft-id must be negative NAIF codes and "
              "--max-error-us a number", file=sys.stderr)
        return 2
    try:
        table, read = export_sclk(args.bag, args.out, args.max_error_us * 1e-6, clock_id,
                                  args.spacecraft_id, on_warning=_print_warning,
                                  progress=not args.quiet, orbits=orbits)
    except (SclkError, BagReadError, OSError) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    for line in read.rejected:
        _print_warning(f"refused: {line}")
    negative = sum(j.size_s < 0 for j in table.jumps if j.kind != "reset")
    print(f"wrote {args.out}: SCLK ID {clock_id}, {table.encoded_ticks.size} records, "
          f"{table.partition_start.size} partition(s), {len(table.orbits)} orbit(s) "
          f"{table.orbits[0].orbit}..{table.orbits[-1].orbit} from {len(read.solutions)} "
          "ClockSolution message(s)")
    print(f"max deviation from the clock model {table.achieved_error_s * 1e6:.3f} us in the "
          f"kernel's arithmetic, + up to {table.rounding_s * 1e6:.3f} us of rounding elsewhere "
          f"and in SPICE's TDT -> ET (stated maximum {args.max_error_us:g} us; "
          f"{table.checked_ticks} ticks checked)")
    print(f"{len(table.jumps)} discontinuit(ies) ({negative} negative: ET -> SCLK ambiguous "
          f"there), {len(table.gaps)} gap(s) without a model; see the kernel's comments")
    if read.rejected:
        print(f"{len(read.rejected)} ClockSolution message(s) refused (listed in the kernel)")
    sys.stdout.flush()
    _final_summary("export-sclk", read.warnings, read.damage)
    return 1 if read.rejected or read.damaged else 0


def _cmd_export_times(args) -> int:
    """Solutions bag -> per-format emission UTC, its formal error and the delay source
    (hipcal_ros.corrected_times), as CSV or Parquet. Exit 0; 2 when nothing could be
    written (no bag, no corrected nor tagged time in it, Parquet without pyarrow, an
    unwritable file)."""
    import pathlib

    import numpy as np

    from .bag import BagReadError
    from .corrected_times import SOURCES, read_times, source_shares, write_times
    name = "hipcal export-times"
    out = pathlib.Path(args.out)
    if out.suffix not in (".csv", ".parquet"):
        print(f"{name}: --out must end in .csv or .parquet, not {out.name!r}", file=sys.stderr)
        return 2
    try:
        times = read_times(args.bag)
        write_times(times, out)
    except (ValueError, BagReadError, OSError) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    n = times["format_counter"].size
    covered = int(np.isfinite(times["utc_clock_s"]).sum())
    print(f"wrote {out}: {n} format(s), {covered} with a clock-model UTC")
    for code, share in source_shares(times).items():
        parts = ", ".join(f"{s} {share[s] * 100:.1f} %" for s in SOURCES if share[s] > 0)
        print(f"  {code}: {int(share['formats'])} formats, delay from {parts}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hipcal", description="Timing and calibrations of a scanning astrometry satellite "
        "(Hipparcos chapter 8) as ROS 2 nodes.")
    parser.add_argument("--version", action="version", version=f"hipcal_ros {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = commands.add_parser("simulate", help="simulate a mission: raw telemetry bag DIR/raw "
                              "and its truth DIR/truth")
    sim.add_argument("--days", type=float, required=True, help="length of the simulated span, days")
    sim.add_argument("--seed", type=int, required=True, help="random seed (same seed, same bytes)")
    sim.add_argument("--start", help="start date YYYY-MM-DD[THH:MM:SS] UTC (default: scenario's)")
    sim.add_argument("--scenario", help="scenario YAML merged over the default")
    sim.add_argument("--out", required=True, help="output directory")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.add_argument("--workers", type=int, default=1,
                     help="2: the attitude runs ahead in a second process (the same bytes)")
    sim.add_argument("--chunk-days", type=float, default=0.0,
                     help="split the raw bag into files of this many days each (default: one file)")
    sim.set_defaults(func=_cmd_simulate)

    rep = commands.add_parser("reprocess", help="replay a bag through every node over DDS and "
                              "record the solutions")
    rep.add_argument("bag", nargs="?", help="bag directory or bare .mcap file (not needed by "
                     "--part nodes)")
    rep.add_argument("--out", help="solutions bag directory to write (required, but by --part "
                     "replay)")
    rep.add_argument("--part", choices=("all", "replay", "nodes"), default="all",
                     help="run the whole pipeline here (all, default), or one half of a run "
                     "across two hosts: replay (the host with the bag) or nodes (the "
                     "calibration nodes and the recorder); both halves with the same --node, "
                     "--params and --record-raw, in one exported ROS_DOMAIN_ID, with "
                     "--interface")
    rep.add_argument("--params", help="ROS params file given to every node")
    rep.add_argument("--single-process", action="store_true",
                     help="compose every node in one process on one executor")
    rep.add_argument("--record-raw", action="store_true", help="record the raw input too")
    rep.add_argument("--node", action="append", metavar="NODE",
                     help="calibration node to run (registry name or module:Class; repeatable; "
                     "default: every calibration node)")
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    rep.add_argument("--linger", type=float, default=75.0, metavar="S",
                     help="after the recorder closed the bag, stop (and name) the nodes still "
                     "running after S seconds, exit 1 (default 75: beyond a producer's "
                     "consumer_timeout, 60 s)")
    rep.add_argument("--kill-after", type=_seconds, default=10.0, metavar="S",
                     help="a node still running S seconds after its SIGTERM has its threads' "
                     "stacks logged and is killed (default 10; launch's sigkill_timeout)")
    rep.add_argument("--rate", metavar="R",
                     help="replay at R times real time (data time), or afap: as fast as the "
                     "nodes take it (default: the params file's replay rate, else afap); "
                     "the solutions are the same at any rate")
    rep.add_argument("--clock", type=float, metavar="HZ",
                     help="replay publishes /clock (data time) at HZ, wall clock (default: the "
                     "params file's replay clock, else none)")
    rep.add_argument("--peer-timeout", type=_seconds, metavar="S",
                     help="with --part: fail (exit 1, saying so) when the other half has not "
                     "shown itself in S seconds (default: replay's consumer_timeout, 600)")
    loop = rep.add_mutually_exclusive_group()
    loop.add_argument("--loop", type=int, metavar="N",
                      help="run the whole pipeline on the bag N times, each loop a new run "
                      "(new nodes: data time starts again), each loop's bag "
                      "OUT/loop_NNNN, a line per loop in OUT/loops.jsonl (a soak; "
                      "bench/bench_soak.py)")
    loop.add_argument("--loop-for", type=_seconds, metavar="S",
                      help="as --loop, starting loops while less than S seconds of wall time "
                      "have passed (the last runs to its end)")
    _dds_options(rep)
    rep.set_defaults(func=_cmd_reprocess)

    sol = commands.add_parser("solve", help="run the calibrations directly on a bag, in one "
                              "process without DDS (the reference of reprocess)")
    sol.add_argument("bag", nargs="+", help="bag directory or bare .mcap file; several, or "
                     "a directory of bags: an archive, read as one stream")
    sol.add_argument("--out", required=True, help="solutions bag directory to write")
    sol.add_argument("--workers", type=int, metavar="N",
                     help="cut the archive into shards of data time and solve them on a dask "
                     "LocalCluster of N processes, merged into one bag")
    sol.add_argument("--scheduler", metavar="ADDRESS",
                     help="solve the shards on the dask cluster at ADDRESS (e.g. "
                     "tcp://host:8786, started with `dask scheduler` / `dask worker`)")
    sol.add_argument("--shard-days", type=float, metavar="D",
                     help="own span of each shard, days of data (default: the archive's span "
                     "over --workers, at least 2 days: each shard re-reads the stages' "
                     "look-back and look-ahead)")
    sol.add_argument("--look-back-h", type=float, metavar="H",
                     help="data a shard reads before its span, hours (default: the stages' "
                     "look-back from their parameters)")
    sol.add_argument("--look-ahead-h", type=float, metavar="H",
                     help="data a shard reads after its span, hours (default: the stages' "
                     "look-ahead, revisions included)")
    sol.add_argument("--cross-check-h", type=float, default=12.0, metavar="H",
                     help="hours each side of a cut solved by both neighbours with their full "
                     "reach and compared (default 12; 0: no cross-check)")
    sol.add_argument("--params", help="ROS params file (the nodes' parameters)")
    sol.add_argument("--node", action="append", metavar="NODE",
                     help="calibration node whose stage to run (repeatable; default: all)")
    sol.add_argument("--quiet", action="store_true", help="no progress bar")
    sol.set_defaults(func=_cmd_solve)

    rpt = commands.add_parser("report", help="figures (PNG), tables, summary.md and index.html "
                              "of a solutions bag")
    rpt.add_argument("bag", help="solutions bag directory or .mcap (of hipcal solve/reprocess)")
    rpt.add_argument("--out", required=True, help="report directory: new, empty or a previous "
                     "report (replaced)")
    rpt.add_argument("--truth", help="simulator truth directory: overlays, residual panels and "
                     "the accuracy checks")
    rpt.add_argument("--raw", help="the raw bag the solutions came from (its ephemeris gives "
                     "the perigee longitude and local time)")
    rpt.add_argument("--quiet", action="store_true", help="no progress bar")
    rpt.set_defaults(func=_cmd_report)

    lau = commands.add_parser("launch", help="start the nodes of a launch YAML as processes")
    lau.add_argument("file", help="launch file: ros2 launch YAML (launch: - node: {pkg, exec, "
                     "name, namespace, param, remap}) or the older nodes: list; see "
                     "config/launch/")
    lau.add_argument("--sigterm-timeout", type=float, default=5.0, metavar="S",
                     help="after the forwarded SIGINT, SIGTERM the nodes still running after "
                     "S seconds (ros2 launch's sigterm_timeout; default 5)")
    lau.add_argument("--sigkill-timeout", type=float, default=5.0, metavar="S",
                     help="then SIGKILL those still running S seconds later (default 5)")
    _dds_options(lau)
    lau.set_defaults(func=_cmd_launch)

    demo = commands.add_parser("demo", help="run the main job on the built-in simulated mission")
    demo.add_argument("--out", default="out/demo", help="output directory: new, empty, or a "
                      "previous demo output (whose raw/, truth/, solutions/, report/ are "
                      "replaced)")
    demo.add_argument("--days", type=float, default=2.0, help="simulated span, days")
    demo.add_argument("--seed", type=int, default=1, help="random seed")
    demo.set_defaults(func=_cmd_demo)

    mon = commands.add_parser("monitor", help="live view of the solution topics, their "
                              "nodes' diagnostics and the replay (and a Foxglove bridge)")
    mon.add_argument("--once", action="store_true", help="wait for what is there (matched "
                     "publishers, their transient_local history, a status of each node) and "
                     "print one snapshot as text; exit 1 if --timeout came first")
    mon.add_argument("--timeout", type=float, metavar="S", help="--once: wait at most S s "
                     "(default 30); live: stop after S s (default: at Ctrl-C)")
    mon.add_argument("--foxglove", action="store_true", help="also serve the raw and "
                     "solution topics and /clock (replay time) to Foxglove over WebSocket")
    mon.add_argument("--port", type=int, default=8765, help="Foxglove WebSocket port "
                     "(default 8765; 0: any free port)")
    mon.add_argument("--width", type=int, help="--once: text width (default 120)")
    mon.set_defaults(func=_cmd_monitor)

    par = commands.add_parser("params", help="print a node's params file (every parameter "
                              "at its default, with description, type and range)")
    par.add_argument("node", nargs="*", help="node name (default: every node)")
    how = par.add_mutually_exclusive_group()
    how.add_argument("--write", action="store_true",
                     help="write the shipped hipcal_ros/config/<node>.yaml files instead (and, "
                     "for every node, config/launch/reprocess.yaml)")
    how.add_argument("--check", action="store_true",
                     help="exit 1 when a shipped file is not what would be written")
    par.set_defaults(func=_cmd_params)

    sclk = commands.add_parser("export-sclk", help="write the clock solutions of a bag as a "
                               "NAIF SPICE SCLK kernel (type 1, OBT -> TDT)")
    sclk.add_argument("bag", help="solutions bag directory or bare .mcap file")
    sclk.add_argument("--out", required=True, help="kernel file to write (.tsc)")
    sclk.add_argument("--max-error-us", type=float, default=1.0, metavar="US",
                      help="maximum deviation of the kernel from the clock model, us "
                      "(default 1)")
    sclk.add_argument("--id", type=int, metavar="N", help="SCLK ID (negative): sct2e's first "
                      "argument; the kernel's variables end in -N (default: the spacecraft ID)")
    sclk.add_argument("--spacecraft-id", type=int, default=-999, metavar="N",
                      help="NAIF ID of the spacecraft (default -999, a placeholder)")
    sclk.add_argument("--orbits", metavar="FIRST:LAST", help="export these orbits only")
    sclk.add_argument("--quiet", action="store_true", help="no progress bar")
    sclk.set_defaults(func=_cmd_export_sclk)

    tim = commands.add_parser("export-times", help="write every format's emission UTC, its "
                              "formal error and its station delay's source (hand-over, clock "
                              "bridge, none) from a solutions bag, as CSV or Parquet")
    tim.add_argument("bag", help="solutions bag directory or bare .mcap file")
    tim.add_argument("--out", required=True, help="file to write: .csv, or .parquet (needs "
                     "pyarrow)")
    tim.set_defaults(func=_cmd_export_times)

    bag = commands.add_parser("bag", help="inspect and repair rosbag2 MCAP bags")
    bag_commands = bag.add_subparsers(dest="bag_command", required=True, metavar="SUBCOMMAND")
    info = bag_commands.add_parser("info", help="topics, types, counts and QoS of a bag")
    info.add_argument("path", help="bag directory or .mcap file")
    info.add_argument("--no-check", dest="check", action="store_false",
                      help="do not read every chunk (no CRC check): summary only, fast on "
                      "big bags")
    info.set_defaults(func=_cmd_bag_info)
    rec = bag_commands.add_parser("recover", help="rebuild a finished bag from a killed "
                                  "writer's file (every complete chunk)")
    rec.add_argument("path", help="torn .mcap file or bag directory")
    rec.add_argument("--out", help="output bag directory (default: <name>-recovered)")
    rec.set_defaults(func=_cmd_bag_recover)
    spl = bag_commands.add_parser("split", help="cut a bag by log time into one bag per D "
                                  "days (an archive for `hipcal solve --workers`)")
    spl.add_argument("path", help="bag directory or .mcap file")
    spl.add_argument("--out", required=True, help="directory of the parts (part_000, ...)")
    spl.add_argument("--days", type=float, default=1.0, help="days of log time per part "
                     "(default 1)")
    spl.set_defaults(func=_cmd_bag_split)
    return parser


def main(argv: list[str] | None = None) -> int:
    from . import stacks
    stacks.enable()
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        # the reader of our output left (`hipcal bag info BAG | head`): end quietly, as
        # command-line tools do, with the status of a process ended by SIGPIPE
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13


if __name__ == "__main__":
    sys.exit(main())
