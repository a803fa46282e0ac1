"""Files of a simulated run: ``timeseries.csv`` (named columns with units), ``summary.json``
(:func:`neuromech.metrics.summarize`, strict JSON) and, on request, ``run.png``
(:func:`neuromech.plots.plot_run`), written atomically into one folder by :func:`write_outputs`.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from neuromech.metrics import json_ready, summarize
from neuromech.plots import plot_run

if TYPE_CHECKING:
    from neuromech.runner import SimResult

__all__ = ["OUTPUT_FILES", "write_outputs", "write_summary", "write_timeseries"]

#: state columns renamed in ``timeseries.csv`` so that every column name is unique
STATE_COLUMN_RENAMES = {"time [s]": "state_time [s]"}

#: the files a run writes into its output folder
OUTPUT_FILES = ("timeseries.csv", "summary.json", "run.png")


def write_outputs(res: SimResult, out_dir: Path, participant=None, plot: bool = False, reference=None) -> dict:
    """Write ``timeseries.csv``, ``summary.json`` (and with ``plot`` ``run.png``) into
    ``out_dir``; return the summary (R against ``reference`` when given, a
    :class:`neuromech.reference_data.ReferenceData`).

    Atomic: the files are written into a temporary folder beside ``out_dir`` and moved in at
    the end, so ``out_dir`` holds one complete run or nothing new.  A folder that holds only
    a previous run's files is swapped for the new one; in a folder with other files the run's
    files are replaced one by one (each atomically) and stale ones removed.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"{out_dir} exists and is not a folder")
    parent = out_dir.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    try:
        summary = _write_files(res, tmp, participant, plot, reference)
        _install(tmp, out_dir)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return summary


def write_timeseries(res: SimResult, path: str | Path) -> Path:
    """``path``: CSV with a header row of unique named columns with units (``time [s]``, every
    state but the delay buffers, every output) and one row per recorded sample.  The state's own
    clock (its ``time`` block, the same instants) is the column ``state_time [s]``."""
    from neuromech.walker import output_layout, state_layout

    L, Y = state_layout(res.cfg), output_layout()
    names = L.column_names()
    keep = [k for k, n in enumerate(names) if not n.startswith("buf_")]
    header = ["time [s]"] + [STATE_COLUMN_RENAMES.get(names[k], names[k]) for k in keep] + Y.column_names()
    if len(set(header)) != len(header):
        raise AssertionError(f"duplicate timeseries columns: {sorted({h for h in header if header.count(h) > 1})}")
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(res.t)):
            w.writerow([f"{res.t[i]:.6g}"] + [f"{v:.9g}" for v in res.X[i, keep]] + [f"{v:.9g}" for v in res.Y[i]])
    return path


def write_summary(summary: dict, path: str | Path) -> Path:
    """``path``: the summary as strict JSON (``null``, never NaN)."""
    path = Path(path)
    path.write_text(json.dumps(json_ready(summary), indent=1, allow_nan=False))
    return path


def _write_files(res: SimResult, folder: Path, participant, plot: bool, reference=None) -> dict:
    write_timeseries(res, folder / "timeseries.csv")
    summary = summarize(res) if reference is None else summarize(res, reference)
    if participant is not None:
        summary["participant"] = json_ready({"name": participant.name, "body_mass_kg": participant.body_mass_kg,
                                             "height_m": participant.height_m})
    write_summary(summary, folder / "summary.json")
    if plot:
        plot_run(res, folder / "run.png")
    return summary


def _install(tmp: Path, out_dir: Path) -> None:
    """Move the finished files of ``tmp`` into ``out_dir`` (see :func:`write_outputs`)."""
    if out_dir.is_dir() and not any(out_dir.iterdir()):
        try:
            out_dir.rmdir()
        except OSError:
            pass
    if not out_dir.exists():
        os.rename(tmp, out_dir)
        return
    names = {p.name for p in out_dir.iterdir()}
    if names and names <= set(OUTPUT_FILES) and all((out_dir / n).is_file() for n in names):
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.absolute().parent))
        try:
            os.rename(out_dir, old / "run")
        except OSError:  # e.g. the current directory: replace the files one by one below
            shutil.rmtree(old, ignore_errors=True)
        else:
            try:
                os.rename(tmp, out_dir)
            except OSError:
                os.rename(old / "run", out_dir)
                raise
            finally:
                shutil.rmtree(old, ignore_errors=True)
            return
    new = [p.name for p in tmp.iterdir()]
    for n in new:
        os.replace(tmp / n, out_dir / n)
    for n in OUTPUT_FILES:
        if n not in new and (out_dir / n).is_file():
            (out_dir / n).unlink()
