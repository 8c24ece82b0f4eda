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


def run_domain_id(seed: int | None = None) -> int:
    """A ROS_DOMAIN_ID of this run's own (for commands that start several processes).

    A user-set ROS_DOMAIN_ID is kept, so that such a run can be joined from outside.
    """
    if DOMAIN_VAR in os.environ and os.environ[DOMAIN_VAR].strip():
        return int(os.environ[DOMAIN_VAR])
    seed = os.getpid() if seed is None else seed
    return 1 + seed % MAX_RUN_DOMAIN_ID


def child_env(domain_id: int) -> dict[str, str]:
    """Environment for a child process of a multi-process run."""
    env = dict(os.environ)
    env.setdefault(DISCOVERY_VAR, "LOCALHOST")
    env[DOMAIN_VAR] = str(domain_id)
    return env
