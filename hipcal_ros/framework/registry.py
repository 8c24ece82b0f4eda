"""The calibrations of the package, found rather than listed: every
``hipcal_ros/calibrations/<name>/plugin.py`` defines ``PLUGIN = Calibration(...)``, and this
module finds them. Adding a calibration edits no file here (nor report/, accuracy.py,
monitor/, solve.py, setup.py or nodes/).

A plugin names its parts as ``"module:attr"`` strings and module names, resolved only when
used, so that reading the registry imports neither rclpy nor numpy: ``hipcal solve`` takes
the stages from here, ``hipcal report`` the figure and accuracy modules, the monitor the
panel modules, ``nodes/registry.py`` the node shells and setup.py (which may not import the
package) the node names, by reading the plugin files as text (:func:`static_nodes`).

This module imports the standard library only: setup.py loads it by its path.
"""
from __future__ import annotations

import ast
import dataclasses
import importlib
import pathlib
import pkgutil
from typing import Any

#: where the calibration packages live
PACKAGE = "hipcal_ros.calibrations"
#: the attribute of a plugin module that holds its declaration
ATTRIBUTE = "PLUGIN"


class PluginError(ValueError):
    """A plugin.py that does not declare a usable calibration (the file and why)."""


@dataclasses.dataclass(frozen=True)
class Calibration:
    """One calibration, as its ``plugin.py`` declares it.

    ``name`` is the node's name everywhere: ``hipcal-<name>``, ``--node <name>``, the params
    file's section and the stage's ``name``. ``stage`` and ``node`` are ``"module:Class"``:
    the ROS-free :class:`~hipcal_ros.estimators.base.Stage` (what ``hipcal solve`` runs) and
    its rclpy shell (a ``StageNode``). ``report``, ``panels`` and ``accuracy`` are modules
    that register, when imported, figures and tables (:mod:`hipcal_ros.report.registry`),
    monitor panels (:mod:`hipcal_ros.monitor.registry`) and accuracy checks
    (:func:`hipcal_ros.accuracy.check`). ``params`` is the params file under
    ``hipcal_ros/config/`` (written by ``hipcal params <name>``).
    """

    name: str
    stage: str
    node: str
    report: tuple[str, ...] = ()
    panels: tuple[str, ...] = ()
    accuracy: tuple[str, ...] = ()
    params: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise PluginError(f"calibration name {self.name!r}: not an identifier")
        for field in ("stage", "node"):
            target = getattr(self, field)
            if not isinstance(target, str) or target.count(":") != 1:
                raise PluginError(f"calibration {self.name}: {field}={target!r} is not "
                                  "'module:Class'")
        for field in ("report", "panels", "accuracy"):
            value = getattr(self, field)
            if isinstance(value, str):   # a single module given bare
                object.__setattr__(self, field, (value,))
        if not self.params:
            object.__setattr__(self, "params", f"{self.name}.yaml")

    def stage_class(self) -> Any:
        """The stage class (imports the stage's module: numpy, scipy; never rclpy)."""
        return resolve(self.stage)

    def node_class(self) -> Any:
        """The node class (imports rclpy)."""
        return resolve(self.node)


def resolve(target: str) -> Any:
    """The object named by ``"module:attr"``."""
    module_name, _, attr = target.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def _package_dir() -> pathlib.Path:
    return pathlib.Path(__file__).resolve().parent.parent / "calibrations"


def calibrations() -> dict[str, Calibration]:
    """Every calibration of the package, by name, in name order (each plugin module is
    imported: they import only this module)."""
    found: dict[str, Calibration] = {}
    for info in sorted(pkgutil.iter_modules([str(_package_dir())]), key=lambda m: m.name):
        if not info.ispkg or not (_package_dir() / info.name / "plugin.py").is_file():
            continue
        module_name = f"{PACKAGE}.{info.name}.plugin"
        plugin = getattr(importlib.import_module(module_name), ATTRIBUTE, None)
        if not isinstance(plugin, Calibration):
            raise PluginError(f"{module_name}: no {ATTRIBUTE} = Calibration(...)")
        if plugin.name in found:
            raise PluginError(f"{module_name}: calibration {plugin.name!r} declared twice")
        found[plugin.name] = plugin
    return dict(sorted(found.items()))


def calibration(name: str) -> Calibration:
    """The calibration called ``name``; ValueError listing the known ones."""
    known = calibrations()
    if name not in known:
        raise ValueError(f"unknown calibration '{name}': one of {sorted(known)}")
    return known[name]


def modules(part: str) -> list[str]:
    """The modules every calibration lists for ``part`` (report, panels, accuracy), in
    calibration name order."""
    return [m for c in calibrations().values() for m in getattr(c, part)]


def import_modules(part: str) -> list[str]:
    """Import what :func:`modules` lists (they register themselves); their names."""
    names = modules(part)
    for name in names:
        importlib.import_module(name)
    return names


# -- without importing anything (setup.py) ------------------------------------------------
def _literal_call(path: pathlib.Path, call_name: str, target: str) -> dict[str, Any]:
    """The keyword arguments of ``target = call_name(...)`` in ``path``, as literals."""
    tree = ast.parse(path.read_text(), str(path))
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and node.targets[0].id == target
                and isinstance(node.value, ast.Call)):
            func = node.value.func
            called = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            if called != call_name or node.value.args:
                break
            try:
                return {k.arg: ast.literal_eval(k.value) for k in node.value.keywords
                        if k.arg is not None}
            except ValueError as exc:
                raise PluginError(f"{path}: {target} must be given literals only ({exc})") \
                    from None
    raise PluginError(f"{path}: no {target} = {call_name}(name=..., ...) with keywords")


def static_calibrations(package_dir: pathlib.Path | str | None = None) -> dict[str, Calibration]:
    """What :func:`calibrations` finds, read from the plugin files as text (nothing
    imported): ``package_dir`` is the ``hipcal_ros`` directory."""
    root = pathlib.Path(package_dir) / "calibrations" if package_dir else _package_dir()
    found: dict[str, Calibration] = {}
    for path in sorted(root.glob("*/plugin.py")):
        plugin = Calibration(**_literal_call(path, "Calibration", ATTRIBUTE))
        if plugin.name in found:
            raise PluginError(f"{path}: calibration {plugin.name!r} declared twice")
        found[plugin.name] = plugin
    return dict(sorted(found.items()))


def service_nodes_static(package_dir: pathlib.Path | str | None = None) -> dict[str, str]:
    """``nodes/registry.py``'s SERVICE_NODES (the nodes that are not calibrations), read as
    text."""
    root = pathlib.Path(package_dir) if package_dir else _package_dir().parent
    tree = ast.parse((root / "nodes" / "registry.py").read_text())
    for node in tree.body:
        target: ast.expr
        if isinstance(node, ast.AnnAssign):
            target, value = node.target, node.value
        elif isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
        else:
            continue
        if isinstance(target, ast.Name) and target.id == "SERVICE_NODES" and value is not None:
            return dict(ast.literal_eval(value))
    raise PluginError(f"{root / 'nodes' / 'registry.py'}: no SERVICE_NODES = {{...}}")


def static_nodes(package_dir: pathlib.Path | str | None = None) -> dict[str, str]:
    """Every node, name -> ``"module:Class"``, read from the files as text: what setup.py
    makes a ``hipcal-<name>`` console script of. Equal to ``nodes.registry.NODES`` (a test)."""
    nodes = service_nodes_static(package_dir)
    for name, plugin in static_calibrations(package_dir).items():
        if name in nodes:
            raise PluginError(f"calibration {name!r} has the name of a service node")
        nodes[name] = plugin.node
    return nodes
