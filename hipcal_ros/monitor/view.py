"""Drawing the monitor's state with ``rich`` (ROS-free): the replay line, raw topics, and a
panel per solution topic (latest solution, its age and lag, the publishing node's
diagnostics level and reason, a sparkline per series). ``snapshot_text`` renders it as plain
text for ``--once``."""
from __future__ import annotations

import datetime as dt
import io
import math

from rich.console import Console, Group
from rich.panel import Panel as RichPanel
from rich.table import Table
from rich.text import Text

from .model import MonitorState

BARS = "▁▂▃▄▅▆▇█"
LEVEL_STYLE = {"OK": "green", "WARN": "yellow", "ERROR": "bold red", "STALE": "magenta"}


def sparkline(values) -> str:
    """One character per value, scaled between the series' min and max."""
    values = [v for v in values if math.isfinite(v)]   # NaN: undetermined, not drawn
    if not values:
        return ""
    lo, hi = min(values), max(values)
    if hi == lo:
        return BARS[3] * len(values)
    return "".join(BARS[min(len(BARS) - 1, int((v - lo) / (hi - lo) * len(BARS)))]
                   for v in values)


def iso_utc(utc_s: float | None) -> str:
    if utc_s is None:
        return "-"
    return dt.datetime.fromtimestamp(utc_s, dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


def duration_text(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.2f} h"


def replay_lines(state: MonitorState) -> Text:
    text = Text()
    if not state.replays:
        text.append("replay: none seen (no ReplayStatus)\n", style="dim")
    for name, r in sorted(state.replays.items()):
        text.append(f"replay {name}: ", style="bold")
        text.append(f"{r.state}", style="cyan")
        text.append(f" | data {iso_utc(r.data_utc_s or None)} UTC | {100 * r.fraction_done:.1f} % "
                    f"({r.published}/{r.total} messages) | {r.achieved_rate:,.0f}x real time\n")
    return text


def raw_table(state: MonitorState, now_s: float) -> Table:
    table = Table(title="raw topics", title_justify="left", expand=False)
    for column in ("topic", "messages", "rate", "MB", "data time (UTC)", "ended"):
        table.add_column(column, justify="right" if column in ("messages", "rate", "MB")
                         else "left")
    for topic, raw in sorted(state.raw.items()):
        published = state.published(topic)
        ended = "-" if published is None else f"yes ({published})"
        if published is not None and raw.received < published:
            # volatile topics: what went out before we matched, or while we lagged
            ended = f"yes ({published}; {published - raw.received} not seen here)"
        table.add_row(topic, str(raw.received), f"{raw.rate_hz(now_s):.1f}/s",
                      f"{raw.bytes / 1e6:.2f}", iso_utc(raw.data_utc_s), ended)
    return table


def solution_panel(state: MonitorState, topic: str, now_s: float) -> RichPanel:
    ts = state.topics[topic]
    node = ts.publishers[0] if ts.publishers else "/" + ts.panel.node
    if not ts.publishers and ts.received == 0 and node not in state.diagnostics:
        level, reason = "-", "no publisher in the graph"
    else:
        level, reason = state.node_level(node, now_s)
    published = state.published(topic)
    head = Text()
    head.append(f"{node} ", style="bold")
    head.append(level, style=LEVEL_STYLE.get(level, ""))
    head.append(f" {reason}\n" if reason else "\n")
    head.append(f"orbit {ts.orbit if ts.orbit is not None else '-'} | received {ts.received}"
                + (f" of {published} published" if published is not None else "")
                + f" | data {iso_utc(ts.data_utc_s)} UTC"
                + f" | age {duration_text(None if ts.wall_s is None else now_s - ts.wall_s)}"
                + f" | lag {duration_text(state.lag_s(topic))} of data time")
    if ts.error:
        head.append(f"\npanel error: {ts.error}", style="red")
    body: list = [head]
    if ts.rows:
        table = Table(show_header=False, box=None, pad_edge=False)
        table.add_column("key", style="bold")
        table.add_column("value", justify="right")
        table.add_column("series")
        for row in ts.rows:
            table.add_row(row.key, row.value_text(), sparkline(ts.series.get(row.key, ())))
        body.append(table)
    elif ts.received == 0:
        body.append(Text("no message yet", style="dim"))
    return RichPanel(Group(*body), title=f"{ts.panel.title}  {topic}", title_align="left")


def render(state: MonitorState, now_s: float, topics: list[str] | None = None) -> Group:
    """The whole view; ``topics``: the solution topics to draw (default: every panel)."""
    shown = topics if topics is not None else list(state.topics)
    parts: list = [replay_lines(state), raw_table(state, now_s)]
    parts += [solution_panel(state, t, now_s) for t in shown]
    others = sorted(set(state.diagnostics) - {p for t in shown for p in
                                              (state.topics[t].publishers
                                               or ["/" + state.topics[t].panel.node])})
    if others:
        table = Table(title="other nodes (/diagnostics)", title_justify="left")
        table.add_column("node")
        table.add_column("level")
        table.add_column("reason")
        for name in others:
            level, reason = state.node_level(name, now_s)
            table.add_row(name, Text(level, style=LEVEL_STYLE.get(level, "")), reason)
        parts.append(table)
    return Group(*parts)


def snapshot_text(state: MonitorState, now_s: float, topics: list[str] | None = None,
                  width: int = 120) -> str:
    """The view as plain text (no colour, no terminal control)."""
    out = io.StringIO()
    console = Console(file=out, width=width, color_system=None, force_terminal=False,
                      legacy_windows=False)
    console.print(render(state, now_s, topics))
    return out.getvalue()
