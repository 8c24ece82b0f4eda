"""Process environment for DDS: keep discovery on this machine unless the user asked otherwise,
and give each multi-process run a ROS_DOMAIN_ID of its own.

Imported (and applied) before rclpy.init, since the rmw reads these variables at context start.

Domain ids are reserved with ``ros-domain-coordinator`` (what ROS 2's own tests use): a run
binds the local TCP port 32768 + id for as long as it lives, so two runs started at the same
moment can never pick the same id, and an id is free again when its run ends, however it
ends. A node started alone (``hipcal-<node>``) reserves nothing and uses the user's
ROS_DOMAIN_ID (default 0), so that nodes started by hand in several shells find each other.
"""
from __future__ import annotations

import contextlib
import os

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DOMAIN_VAR = "ROS_DOMAIN_ID"
#: Run domains are 1..RUN_DOMAIN_IDS (ros-domain-coordinator's range; 0 stays the user's).
RUN_DOMAIN_IDS = 100
#: Highest ROS_DOMAIN_ID Fast DDS maps to ports on one host.
MAX_DOMAIN_ID = 232

_reservations: list[tuple[int, contextlib.ExitStack]] = []
_run_id: int | None = None


def localhost_discovery() -> None:
    """Default DDS discovery to LOCALHOST; an explicit user setting (e.g. SUBNET) wins."""
    os.environ.setdefault(DISCOVERY_VAR, "LOCALHOST")


def user_domain_id() -> int | None:
    """The user's ROS_DOMAIN_ID, or None when unset or empty; ValueError when invalid."""
    value = os.environ.get(DOMAIN_VAR, "").strip()
    if not value:
        return None
    if not value.isdigit() or int(value) > MAX_DOMAIN_ID:
        raise ValueError(f"{DOMAIN_VAR}={value!r} is not a domain id (0..{MAX_DOMAIN_ID})")
    return int(value)


def domains_seen() -> set[int]:
    """ROS_DOMAIN_IDs in the start-up environment of other processes here, where readable: a
    hint only (nodes started by hand reserve nothing), used to prefer other ids."""
    seen = set()
    me = os.getpid()
    try:
        entries = list(os.scandir("/proc"))
    except OSError:
        return seen
    for entry in entries:
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                env = f.read()
        except OSError:
            continue
        for item in env.split(b"\0"):
            if item.startswith(b"ROS_DOMAIN_ID="):
                value = item[len(b"ROS_DOMAIN_ID="):]
                if value.isdigit():
                    seen.add(int(value))
    return seen


def reserve_domain_id(seed: int | None = None, avoid=None) -> int:
    """Reserve a domain id in 1..RUN_DOMAIN_IDS for the life of this process (or until
    :func:`release_domain_ids`) by binding its coordination port. Candidates start at
    ``seed`` (default: the pid); ids in ``avoid`` (default: :func:`domains_seen`) are tried
    last. RuntimeError when every id is taken."""
    from domain_coordinator import domain_id

    seed = os.getpid() if seed is None else int(seed)
    avoid = domains_seen() if avoid is None else set(avoid)
    order = [1 + (seed + k) % RUN_DOMAIN_IDS for k in range(RUN_DOMAIN_IDS)]
    candidates = iter([d for d in order if d not in avoid] + [d for d in order if d in avoid])
    stack = contextlib.ExitStack()
    try:
        value = stack.enter_context(domain_id(selector=lambda: next(candidates)))
    except RuntimeError:
        stack.close()
        raise RuntimeError(f"no free ROS domain id in 1..{RUN_DOMAIN_IDS}: every one is "
                           "reserved by another run on this machine") from None
    _reservations.append((value, stack))
    return value


def release_domain_ids() -> None:
    """Give back every id this process reserved (they are also freed when it exits)."""
    global _run_id
    while _reservations:
        _value, stack = _reservations.pop()
        stack.close()
    _run_id = None


def run_domain_id(seed: int | None = None) -> int:
    """A ROS_DOMAIN_ID of this run's own (for commands that start several processes), reserved
    once per process and kept while it lives, so that concurrent runs never see each other's
    nodes. A user-set ROS_DOMAIN_ID is kept, so that such a run can be joined from outside."""
    global _run_id
    user = user_domain_id()
    if user is not None:
        return user
    if _run_id is None:
        _run_id = reserve_domain_id(seed)
    return _run_id


def child_env(domain_id: int) -> dict[str, str]:
    """Environment for a child process of a multi-process run."""
    env = dict(os.environ)
    env.setdefault(DISCOVERY_VAR, "LOCALHOST")
    env[DOMAIN_VAR] = str(domain_id)
    return env
