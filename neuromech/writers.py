"""Files of a simulated run: ``timeseries.csv`` (named columns with units), ``summary.json``
(:func:`neuromech.metrics.summarize`, strict JSON) and, on request, ``run.png``
(:func:`neuromech.plots.plot_run`), written atomically into one folder by :func:`write_outputs`.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

from neuromech.atomic import atomic_folder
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
    with atomic_folder(out_dir, OUTPUT_FILES) as tmp:
        summary = _write_files(res, tmp, participant, plot, reference)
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
