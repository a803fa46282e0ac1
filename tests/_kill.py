"""Kill a running command with SIGKILL at a chosen point of its store (for resume tests)."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import time
from collections.abc import Callable
from pathlib import Path


def kill_when(cmd: list[str], cwd: Path, db_file: Path, ready: Callable[[sqlite3.Connection], object],
              timeout_s: float = 180.0) -> tuple[subprocess.Popen, object]:
    """Start ``cmd`` and SIGKILL it as soon as ``ready(db)`` (a read-only connection to its store)
    returns something true; ``(process, that value)`` (value None if the run ended first)."""
    proc = subprocess.Popen(cmd, cwd=str(cwd), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    caught = None
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s and proc.poll() is None:
            if db_file.exists():
                try:
                    db = sqlite3.connect(f"file:{db_file}?mode=ro", uri=True, timeout=1)
                    try:
                        caught = ready(db)
                    finally:
                        db.close()
                except sqlite3.OperationalError:
                    caught = None
                if caught:
                    os.kill(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=30)
                    break
            time.sleep(0.005)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc, caught
