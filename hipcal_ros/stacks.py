"""Stack dumps on request: SIGUSR1 makes a hipcal process write the Python stack of every
thread to its stderr (faulthandler, which answers from C while the main thread is stuck in C
code, e.g. in DDS, where a Python signal handler never runs). A supervisor about to kill a
process that does not stop sends it first, so that the log says where the process hung."""
from __future__ import annotations

import faulthandler
import io
import os
import signal
import sys
import time

DUMP_SIGNAL = signal.SIGUSR1
#: How long a dump is given before the kill that follows it, s.
DUMP_WAIT_S = 1.0


def enable() -> None:
    """Answer DUMP_SIGNAL with a dump of every thread's stack, to stderr. Not where stderr is
    no file (a caller that captured it, e.g. a test calling ``cli.main`` in-process)."""
    try:
        faulthandler.register(DUMP_SIGNAL, file=sys.stderr, all_threads=True, chain=False)
    except (AttributeError, ValueError, io.UnsupportedOperation):
        pass


def dump_then_kill(pid: int, group: bool = False) -> None:
    """Ask ``pid`` (its process group with ``group``) for its stacks, wait DUMP_WAIT_S, then
    SIGKILL it."""
    send = os.killpg if group else os.kill
    try:
        send(pid, DUMP_SIGNAL)
        time.sleep(DUMP_WAIT_S)
        send(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
