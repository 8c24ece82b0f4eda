"""Params files written from what a node declares, never by hand: ``hipcal params <node>``
prints one, and the shipped ``hipcal_ros/config/<node>.yaml`` are its output (a test keeps
them so). A calibration node's parameters are its stage's config dataclass (each field's
default and ``option`` metadata: description, range, choices) followed by the shell's own
(flow control, /diagnostics); a service node's (replay, recorder) are those it declares.

ROS-free: :class:`Param` rows come from a config dataclass here (:func:`config_params`) or
from a node's declarations (``hipcal_ros.nodes.params``), and :func:`render` writes them.
"""
from __future__ import annotations

import dataclasses
import math
import textwrap
from typing import Any, Iterable

import yaml

#: widest line of a generated file
WIDTH = 100


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter: name, default, description and what values it takes."""

    name: str
    default: Any
    description: str = ""
    type_name: str = ""               # bool, int, float, str, str[], ...
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def comment(self, width: int = WIDTH) -> list[str]:
        """The description, wrapped to ``width``, then in brackets type, range, choices,
        read-only (never split across lines)."""
        lines = textwrap.wrap(self.description.strip(), width, break_on_hyphens=False)
        facts = self.facts()
        if facts and lines and len(lines[-1]) + len(facts) + 1 <= width:
            lines[-1] += f" {facts}"
        elif facts:
            lines.append(facts)
        return lines

    def facts(self) -> str:
        """Type, range, choices, read-only, in brackets ('' when none is known)."""
        facts = [self.type_name] if self.type_name else []
        if self.min_value is not None or self.max_value is not None:
            lo = "" if self.min_value is None else _number(self.min_value)
            hi = "" if self.max_value is None else _number(self.max_value)
            facts.append(f"{lo}..{hi}")
        if self.choices and "(one of:" not in self.description:
            facts.append("one of " + ", ".join(self.choices))
        if self.read_only:
            facts.append("read-only")
        return f"[{'; '.join(facts)}]" if facts else ""


def _number(value: float) -> str:
    return repr(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(value)


def _type_name(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        inner = type(value[0]).__name__ if value else "str"
        return f"{inner}[]"
    return type(value).__name__


def config_params(config_class: type) -> list[Param]:
    """The parameters of a stage's config dataclass, in field order (what ``declare_config``
    of a StageNode declares)."""
    out = []
    for f in dataclasses.fields(config_class):
        meta = f.metadata
        factory: Any = f.default_factory
        default = f.default if f.default is not dataclasses.MISSING else factory()
        out.append(Param(f.name, list(default) if isinstance(default, tuple) else default,
                         meta.get("description", ""), _type_name(default),
                         meta.get("min_value"), meta.get("max_value"),
                         tuple(meta.get("choices") or ())))
    return out


def _value(value: Any) -> str:
    """A default as ROS's YAML parser reads it back to the same type (floats keep a point)."""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"non-finite default {value}")
        text = yaml.safe_dump(value).strip().removesuffix("...").strip()
        return text if any(c in text for c in ".eE") else text + ".0"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return yaml.safe_dump(value, default_flow_style=True, width=10 ** 6).strip() \
        .removesuffix("...").strip()


def render(node: str, params: Iterable[Param], title: str = "") -> str:
    """A ROS 2 params file of ``node``: ``<node>: ros__parameters:`` with every parameter at
    its default, each after a comment with its description, type and range."""
    lines = [f"# Parameters of the {node} node (hipcal-{node.replace('_', '-')} --ros-args "
             "--params-file FILE).",
             f"# Written by `hipcal params {node}` from what the node declares; do not edit: "
             "change", "# the declaration (a stage's config dataclass) and run "
             "`hipcal params --write`."]
    if title:
        lines += textwrap.wrap(title, WIDTH - 2, initial_indent="# ",
                               subsequent_indent="# ")
    lines += [f"{node}:", "  ros__parameters:"]
    indent = "    "
    for p in params:
        lines += [f"{indent}# {line}" for line in p.comment(WIDTH - len(indent) - 2)]
        flat = f"{indent}{p.name}: {_value(p.default)}"
        if isinstance(p.default, (list, tuple)) and p.default and len(flat) > WIDTH:
            lines.append(f"{indent}{p.name}:")
            lines += [f"{indent}  - {_value(v)}" for v in p.default]
        else:
            lines.append(flat)
    return "\n".join(lines) + "\n"
