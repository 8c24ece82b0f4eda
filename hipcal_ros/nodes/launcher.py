"""Entry points ``hipcal-<node>``: one per entry of registry.NODES, resolved on demand."""
from __future__ import annotations

import importlib

from .registry import NODES


def node_main(name: str, args: list[str] | None = None) -> int:
    """Run node ``name`` alone (``--ros-args --params-file FILE -p k:=v`` are honoured)."""
    from .base import run
    module_name, class_name = NODES[name].split(":")
    cls = getattr(importlib.import_module(module_name), class_name)
    return run(cls, args)


def __getattr__(attr: str):
    if attr.startswith("main_") and attr[len("main_"):] in NODES:
        name = attr[len("main_"):]
        return lambda: node_main(name)
    raise AttributeError(attr)
