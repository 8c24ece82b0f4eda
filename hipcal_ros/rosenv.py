"""Process environment for DDS: keep discovery on this machine unless the user asked otherwise.

Imported (and applied) before rclpy.init, since the rmw reads these variables at context start.
"""
import os

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DOMAIN_VAR = "ROS_DOMAIN_ID"
#: Domain ids usable on one host (Fast DDS maps each to its own ports up to 232).
MAX_RUN_DOMAIN_ID = 200


def localhost_discovery() -> None:
    """Default DDS discovery to LOCALHOST; an explicit user setting (e.g. SUBNET) wins."""
    os.environ.setdefault(DISCOVERY_VAR, "LOCALHOST")


def domains_in_use() -> set[int]:
    """ROS_DOMAIN_IDs in the environment of other processes on this machine (where readable)."""
    used = set()
    me = os.getpid()
    for entry in os.scandir("/proc"):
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
                    used.add(int(value))
    return used


def run_domain_id(seed: int | None = None) -> int:
    """A ROS_DOMAIN_ID of this run's own (for commands that start several processes): one
    that no other process here uses, so that concurrent runs never see each other's nodes.

    A user-set ROS_DOMAIN_ID is kept, so that such a run can be joined from outside.
    """
    if DOMAIN_VAR in os.environ and os.environ[DOMAIN_VAR].strip():
        return int(os.environ[DOMAIN_VAR])
    seed = os.getpid() if seed is None else seed
    used = domains_in_use()
    for k in range(MAX_RUN_DOMAIN_ID):
        candidate = 1 + (seed + k) % MAX_RUN_DOMAIN_ID
        if candidate not in used:
            return candidate
    return 1 + seed % MAX_RUN_DOMAIN_ID


def child_env(domain_id: int) -> dict[str, str]:
    """Environment for a child process of a multi-process run."""
    env = dict(os.environ)
    env.setdefault(DISCOVERY_VAR, "LOCALHOST")
    env[DOMAIN_VAR] = str(domain_id)
    return env
