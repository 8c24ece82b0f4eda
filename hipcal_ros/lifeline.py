"""Children end with their parent: a node process started by ``hipcal launch`` or
``hipcal reprocess`` (a :class:`hipcal_ros.launch.ProcessGroup`, which puts its pid in
``$HIPCAL_PARENT_PID``) asks the kernel for SIGTERM when that process dies, so that a
``kill -9`` of the parent still finalises the recorder's bag. Standard library only: every
node calls it first thing (``nodes/launcher.py``)."""
from __future__ import annotations

import os
import signal
import sys

#: the environment variable that names the parent to die with
PARENT_VAR = "HIPCAL_PARENT_PID"
#: prctl(2) option
PR_SET_PDEATHSIG = 1


def die_with_parent(signum: int = signal.SIGTERM, parent_pid: int | None = None) -> bool:
    """In a child process: ask the kernel to send ``signum`` when the parent dies
    (``prctl(PR_SET_PDEATHSIG)``), then check that the parent is still the one that started
    us; if it already died (the child was re-parented before the prctl), end now with
    ``signum``. ``parent_pid`` defaults to ``$HIPCAL_PARENT_PID``; without one, nothing is
    done. Returns True when the death signal is armed (Linux only)."""
    if parent_pid is None:
        # taken out of the environment: this process's own children have another parent
        value = os.environ.pop(PARENT_VAR, "")
        if not value.isdigit():
            return False
        parent_pid = int(value)
    if not sys.platform.startswith("linux"):
        return False
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0) != 0:
        return False
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), signum)
    return True
