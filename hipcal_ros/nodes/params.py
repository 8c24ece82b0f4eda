"""What a node declares, as :class:`~hipcal_ros.framework.params.Param` rows: the node is
built bare (no publisher, no timer, nothing started: what ``--help`` does) and its parameter
descriptors are read back, so that the params file lists exactly what the node declares."""
from __future__ import annotations

import sys

from .. import rosenv

rosenv.localhost_discovery(strict=False)  # before rclpy creates any context

import rclpy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from ..framework.params import Param  # noqa: E402
from .base import _TYPE_NAMES, HipcalNode  # noqa: E402

#: parameters every rclpy node has, left out of params files
IMPLICIT = ("use_sim_time", "start_type_description_service")
#: declared by every hipcal node first; listed last (after what is the node's own)
BASE_LAST = ("diagnostics_period_s",)
#: a range end this far out is no bound (int64's or double's extreme)
UNBOUNDED = 9.0e18


def declared_params(node_class) -> tuple[list[Param], str]:
    """(the parameters ``node_class`` declares, in order, its own first; the first line of
    its docstring)."""
    context = rclpy.Context()
    rclpy.init(args=["hipcal-params"], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class.__new__(node_class)
        HipcalNode.__init__(node, getattr(node_class, "default_name", "node"), context=context)
        node.declare_params()
        names = [n for n in node._parameters if n not in IMPLICIT]
        names = [n for n in names if n not in BASE_LAST] + [n for n in names if n in BASE_LAST]
        out = []
        for name in names:
            d = node.describe_parameter(name)
            lo = hi = None
            for r in list(d.floating_point_range) + list(d.integer_range):
                # no bound given: the declaration put the type's extreme there
                lo = None if r.from_value <= -UNBOUNDED else r.from_value
                hi = None if r.to_value >= UNBOUNDED else r.to_value
            value = node.get_parameter(name).value
            if not isinstance(value, (bool, int, float, str)):
                value = list(value)       # arrays come back as array.array or list
            out.append(Param(name, value, d.description,
                             _TYPE_NAMES.get(d.type, "any"), lo, hi, (), bool(d.read_only)))
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    doc = (node_class.__doc__ or sys.modules[node_class.__module__].__doc__ or "").strip()
    return out, doc.split("\n")[0]
