"""OpenSim on the exported files, each call in its own Python process.

The ``casadi`` package and OpenSim's bundled libcasadi cannot be loaded into one process
(``ImportError: undefined symbol``, whichever comes first).  The simulator needs casadi, so
everything here that touches ``opensim`` runs ``python -m neuromech.opensim_tools`` in a
subprocess, which imports opensim and never casadi.  A script that has imported casadi (or
simulated a walk) can therefore call these functions directly::

    from neuromech.opensim_tools import model_info, inverse_dynamics

    info = model_info("out/walker.osim")          # {"mass_kg": ..., "coordinates": [...]}
    sto = inverse_dynamics("out/walker_id_setup.xml")   # runs OpenSim's InverseDynamicsTool

:func:`opensim_available` says whether ``import opensim`` works in a fresh process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

__all__ = ["OpenSimError", "inverse_dynamics", "main", "model_info", "opensim_available", "read_sto"]


class OpenSimError(RuntimeError):
    """OpenSim is not installed, or its process failed (the message holds its last error lines)."""


def _run(*args: str, cwd: str | Path | None = None, timeout: float = 600.0) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"}
    res = subprocess.run([sys.executable, "-m", "neuromech.opensim_tools", *args], capture_output=True, text=True,
                         cwd=cwd, env=env, timeout=timeout)
    if res.returncode != 0:
        tail = "\n".join(res.stderr.strip().splitlines()[-5:])
        raise OpenSimError(f"opensim process failed ({' '.join(args[:1])}): {tail}")
    return res.stdout.strip().splitlines()[-1] if res.stdout.strip() else ""


def opensim_available() -> bool:
    """Whether ``import opensim`` works in a fresh Python process (never imports it here)."""
    try:
        return _run("version", timeout=120.0) != ""
    except (OpenSimError, subprocess.TimeoutExpired):
        return False


def model_info(osim: str | Path) -> dict:
    """``{"mass_kg": total mass (kg), "coordinates": [names], "bodies": [names]}`` of an
    ``.osim`` model, read by OpenSim in its own process."""
    return json.loads(_run("model-info", str(Path(osim).resolve())))


def inverse_dynamics(setup: str | Path) -> Path:
    """Run OpenSim's ``InverseDynamicsTool`` on a setup file (as ``NAME_id_setup.xml`` of
    :func:`neuromech.opensim_export.export`) in its own process, in the setup's folder (OpenSim
    resolves the loads' data file against the working directory); returns the ``.sto`` written."""
    setup = Path(setup).resolve()
    return Path(_run("inverse-dynamics", str(setup), cwd=setup.parent))


def read_sto(path: str | Path) -> dict:
    """The columns of an OpenSim ``.sto``/``.mot`` table (as :func:`inverse_dynamics` writes),
    ``{label: 1-D array}``, read as text (no ``opensim`` import)."""
    import numpy as np

    lines = Path(path).read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip() == "endheader")
    labels = lines[i + 1].split()
    data = np.atleast_2d(np.loadtxt(lines[i + 2:]))
    return {name: data[:, k] for k, name in enumerate(labels)}


# --- the worker: runs in the subprocess; imports opensim, never casadi ---------------------

def _worker(argv: list[str]) -> int:
    import opensim as osim

    cmd, rest = argv[0], argv[1:]
    if cmd == "version":
        print(osim.__version__)
    elif cmd == "model-info":
        model = osim.Model(rest[0])
        state = model.initSystem()
        cs = model.getCoordinateSet()
        bs = model.getBodySet()
        print(json.dumps({"mass_kg": model.getTotalMass(state),
                          "coordinates": [cs.get(i).getName() for i in range(cs.getSize())],
                          "bodies": [bs.get(i).getName() for i in range(bs.getSize())]}))
    elif cmd == "inverse-dynamics":
        import xml.etree.ElementTree as ET

        tool = osim.InverseDynamicsTool(rest[0])
        if not tool.run():
            print("InverseDynamicsTool failed", file=sys.stderr)
            return 1
        out = ET.parse(rest[0]).getroot().find(".//output_gen_force_file").text
        print(str(Path(rest[0]).parent / out))
    else:
        print(f"unknown command {cmd!r}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    """The worker's command line (``version``, ``model-info OSIM``, ``inverse-dynamics SETUP``),
    run by the functions above in their own process; returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: python -m neuromech.opensim_tools {version | model-info OSIM | inverse-dynamics SETUP}\n"
              "Runs OpenSim in this process; casadi must not be loaded in it.")
        return 0 if argv else 2
    if "casadi" in sys.modules:
        print("neuromech.opensim_tools: casadi is loaded in this process; call the functions instead", file=sys.stderr)
        return 2
    return _worker(argv)


if __name__ == "__main__":
    sys.exit(main())
