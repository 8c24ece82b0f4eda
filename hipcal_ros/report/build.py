"""``hipcal report``: run every registered figure and table on a solutions bag and write the
PNGs, ``summary.md`` and ``index.html`` (with the accuracy against the truth when given).
ROS-free apart from decoding messages; headless (Agg)."""
from __future__ import annotations

import dataclasses
import html
import pathlib
import shutil
import time
from typing import Any

from .data import ReportInput, ReportInputError, read_input
from .registry import FIGURES, TABLES, Skip, Table

MARKER = ".hipcal-report"


@dataclasses.dataclass
class FigureResult:
    name: str
    title: str
    caption: str
    path: pathlib.Path
    plotted: dict[str, int]
    seconds: float = 0.0            # drawing and writing it (a measurement, not in the files)


@dataclasses.dataclass
class ReportResult:
    """What a report wrote: figures (name -> FigureResult), tables (name -> (title, Table)),
    skipped (name -> reason), accuracy lines (empty without truth), the index and summary."""
    out: pathlib.Path
    figures: dict[str, FigureResult]
    tables: dict[str, tuple[str, Table]]
    skipped: dict[str, str]
    accuracy: list[str]
    rejected: dict[tuple[str, str], int]
    warnings: list[str]
    index: pathlib.Path
    summary: pathlib.Path
    read_seconds: float = 0.0       # reading and decoding the input


def _check_out(out: pathlib.Path) -> None:
    """A new or empty directory, or a previous report; anything else is refused (before
    anything is read or written)."""
    if out.exists() and not out.is_dir():
        raise ReportInputError(f"--out {out} is a file, not a directory")
    if out.exists() and any(out.iterdir()) and not (out / MARKER).exists():
        raise ReportInputError(f"--out {out} is not empty and not a previous report; "
                               "choose an empty or new directory")


def _prepare_out(out: pathlib.Path) -> None:
    """Replace a previous report (checked by :func:`_check_out`)."""
    _check_out(out)
    if out.exists() and any(out.iterdir()):
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by hipcal report; a rerun replaces this directory\n")


def _load_modules() -> None:
    """Import every calibration's report modules (named in its plugin.py): they register
    their figures and tables."""
    from ..framework.registry import import_modules
    import_modules("report")


def wanted_topics() -> set[str]:
    """Every topic a registered figure or table draws from."""
    _load_modules()
    return ({t for spec in FIGURES for t in spec.topics + spec.optional}
            | {t for tspec in TABLES for t in tspec.topics + tspec.optional})


def _accuracy(data: ReportInput, truth) -> list[str]:
    """The registered checks of :mod:`hipcal_ros.accuracy`, on the messages already read."""
    from ..accuracy import checks
    lines: list[str] = []
    for name, function in checks():
        try:
            text, _ = function(data.messages, truth)
        except Exception as exc:  # a check that cannot run on this bag is reported, not fatal
            text = [f"check could not run: {type(exc).__name__}: {exc}"]
        lines += [f"{name}:"] + [f"  {t}" for t in text]
    return lines


def build_report(solutions_bag, out, truth_dir=None, raw_bag=None,
                 progress: bool = False) -> ReportResult:
    """Write the report of ``solutions_bag`` into ``out`` (see the module docstring)."""
    from matplotlib.figure import Figure

    from .style import DPI
    _load_modules()
    out = pathlib.Path(out)
    _check_out(out)
    truth = None
    if truth_dir is not None:
        from ..sim.truth_reader import load_truth
        try:
            truth = load_truth(truth_dir)
        except (OSError, KeyError, ValueError) as exc:
            raise ReportInputError(f"--truth {truth_dir}: not a simulator truth directory "
                                   f"({type(exc).__name__}: {exc})") from None
    started = time.perf_counter()
    data = read_input(solutions_bag, raw_bag, keep_messages=truth is not None,
                      progress=progress, wanted=wanted_topics())
    read_seconds = time.perf_counter() - started
    _prepare_out(out)
    figures: dict[str, FigureResult] = {}
    skipped: dict[str, str] = {}
    for spec in FIGURES:
        missing = data.missing(spec.topics)
        if missing:
            skipped[spec.name] = f"no {', '.join(missing)} in the input"
            continue
        started = time.perf_counter()
        fig = Figure(figsize=spec.size_in, dpi=DPI, layout="constrained")
        try:
            given = spec.topics + tuple(t for t in spec.optional if data.blocks.get(t))
            plotted = spec.function(fig, {t: data.blocks[t] for t in given}, truth)
        except Skip as why:
            skipped[spec.name] = str(why)
            continue
        fig.suptitle(spec.title, fontsize="large")
        path = out / f"{spec.name}.png"
        fig.savefig(path, dpi=DPI)
        figures[spec.name] = FigureResult(spec.name, spec.title, spec.caption, path, plotted,
                                          time.perf_counter() - started)
    tables: dict[str, tuple[str, Table]] = {}
    for tspec in TABLES:
        missing = data.missing(tspec.topics)
        if missing:
            skipped[tspec.name] = f"no {', '.join(missing)} in the input"
            continue
        try:
            given = tspec.topics + tuple(t for t in tspec.optional if data.blocks.get(t))
            tables[tspec.name] = (tspec.title, tspec.function(
                {t: data.blocks[t] for t in given}, truth))
        except Skip as why:
            skipped[tspec.name] = str(why)
    accuracy = _accuracy(data, truth) if truth is not None else []
    result = ReportResult(out, figures, tables, skipped, accuracy, dict(data.rejected),
                          data.warnings, out / "index.html", out / "summary.md", read_seconds)
    _write_summary(result, data, truth_dir)
    _write_index(result, data, truth_dir)
    return result


def _inputs(data: ReportInput, truth_dir) -> list[str]:
    lines = [f"input: {', '.join(str(p) for p in data.sources)}"]
    counts = ", ".join(f"{t} {len(b)}" for t, b in sorted(data.blocks.items()))
    lines.append(f"messages: {counts}")
    if truth_dir is not None:
        lines.append(f"truth: {truth_dir}")
    for (topic, reason), n in sorted(data.rejected.items()):
        lines.append(f"REJECTED {n} message(s) of {topic}: {reason}")
    lines += [f"warning: {w}" for w in data.warnings]
    return lines


def _md_table(t: Table) -> list[str]:
    out = ["| " + " | ".join(t.columns) + " |", "|" + "---|" * len(t.columns)]
    out += ["| " + " | ".join(row) + " |" for row in t.rows]
    return out + ([f"\n{t.note}"] if t.note else [])


def _write_summary(r: ReportResult, data: ReportInput, truth_dir) -> None:
    md = ["# hipcal report", ""] + [f"- {line}" for line in _inputs(data, truth_dir)] + [""]
    if r.accuracy:
        md += ["## Accuracy against the truth", "", "```"] + r.accuracy + ["```", ""]
    md += ["## Figures", ""]
    for f in r.figures.values():
        points = ", ".join(f"{k} {v}" for k, v in f.plotted.items())
        md += [f"### {f.title}", "", f"![{f.title}]({f.path.name})", "", f.caption, "",
               f"Points plotted: {points}.", ""]
    for name, (title, t) in r.tables.items():
        md += [f"## {title}", ""] + _md_table(t) + [""]
    if r.skipped:
        md += ["## Skipped", ""] + [f"- {n}: {why}" for n, why in r.skipped.items()] + [""]
    r.summary.write_text("\n".join(md))


def _write_index(r: ReportResult, data: ReportInput, truth_dir) -> None:
    e = html.escape
    body = ["<h1>hipcal report</h1>", "<ul>"]
    body += [f"<li>{e(line)}</li>" for line in _inputs(data, truth_dir)] + ["</ul>"]
    if r.accuracy:
        body += ["<h2>Accuracy against the truth</h2>", f"<pre>{e(chr(10).join(r.accuracy))}</pre>"]
    body.append("<h2>Figures</h2>")
    for f in r.figures.values():
        body += [f"<figure><img src='{e(f.path.name)}' alt='{e(f.title)}'>"
                 f"<figcaption><b>{e(f.title)}.</b> {e(f.caption)}</figcaption></figure>"]
    for name, (title, t) in r.tables.items():
        body += [f"<h2>{e(title)}</h2>", "<table><tr>"
                 + "".join(f"<th>{e(c)}</th>" for c in t.columns) + "</tr>"]
        body += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>" for row in t.rows]
        body.append("</table>" + (f"<p>{e(t.note)}</p>" if t.note else ""))
    if r.skipped:
        body += ["<h2>Skipped</h2>", "<ul>"]
        body += [f"<li>{e(n)}: {e(why)}</li>" for n, why in r.skipped.items()] + ["</ul>"]
    style = ("body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em}"
             "img{max-width:100%}figure{margin:2em 0}table{border-collapse:collapse}"
             "td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}")
    r.index.write_text("<!doctype html><html><head><meta charset='utf-8'>"
                       f"<title>hipcal report</title><style>{style}</style></head><body>"
                       + "\n".join(body) + "</body></html>\n")


def describe(r: ReportResult) -> list[str]:
    """Lines for the command's output."""
    lines = [f"report: {len(r.figures)} figure(s), {len(r.tables)} table(s) in {r.out}",
             f"  open {r.index} (or read {r.summary})"]
    lines += [f"  skipped {n}: {why}" for n, why in r.skipped.items()]
    lines += [f"  REJECTED {n} message(s) of {t}: {why}" for (t, why), n in r.rejected.items()]
    return lines


__all__: list[Any] = ["build_report", "describe", "ReportResult", "FigureResult"]
