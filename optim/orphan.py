"""Worker processes that do not outlive their parent.

:func:`exit_with_parent` is called first thing in a worker: on Linux it asks the kernel for
``SIGKILL`` when the parent dies (``prctl(PR_SET_PDEATHSIG)`` through ``ctypes``; the signal
comes as soon as the parent process, or more exactly the thread that started the worker,
exits, however it exits, ``kill -9`` included), and everywhere it starts a daemon thread that
checks every ``poll_s`` seconds whether the parent is still the worker's parent and ends the
worker with ``os._exit`` when it is not.  Either way a killed parent's workers are gone within
a second.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

__all__ = ["exit_with_parent"]

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _death_signal() -> bool:
    """Ask Linux to send SIGKILL to this process when its parent dies; False if unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def exit_with_parent(parent_pid: int, poll_s: float = 0.2) -> None:
    """End this process when ``parent_pid`` (the process that started it) is gone: at once by
    the kernel's death signal on Linux, within ``poll_s`` s (> 0) by a watchdog thread anywhere.
    If the parent is already gone when this is called, exit now (status 1)."""
    _death_signal()
    if os.getppid() != parent_pid:  # the parent died before the death signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
