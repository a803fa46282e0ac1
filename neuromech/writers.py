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

__all__ = ["KEEP_SAMPLES", "OUTPUT_FILES", "TimeseriesWriter", "simulate_to_folder", "summary_text",
           "write_outputs", "write_summary", "write_timeseries"]

#: state columns renamed in ``timeseries.csv`` so that every column name is unique
STATE_COLUMN_RENAMES = {"time [s]": "state_time [s]"}

#: the files a run writes into its output folder
OUTPUT_FILES = ("timeseries.csv", "summary.json", "run.png")


def write_outputs(res: SimResult, out_dir: Path, participant=None, plot: bool = False, reference=None,
                  timeseries: bool = True) -> dict:
    """Write ``timeseries.csv``, ``summary.json`` (and with ``plot`` ``run.png``) into
    ``out_dir``; return the summary (R against ``reference`` when given, a
    :class:`neuromech.reference_data.ReferenceData`).

    Atomic: the files are written into a temporary folder beside ``out_dir`` and moved in at
    the end, so ``out_dir`` holds one complete run or nothing new (``timeseries=False``: no
    ``timeseries.csv``).  A folder that holds only
    a previous run's files is swapped for the new one; in a folder with other files the run's
    files are replaced one by one (each atomically) and stale ones removed.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"{out_dir} exists and is not a folder")
    with atomic_folder(out_dir, OUTPUT_FILES) as tmp:
        if timeseries:
            write_timeseries(res, tmp / "timeseries.csv")
        summary = _write_files(res, tmp, participant, plot, reference)
    return summary


#: samples a command keeps in memory for the summary (120 s at the default 5-ms recording, 12 s
#: at ``--record-every 1``): ~110 MB of records, ~300 MB peak with the summary, whatever the duration
KEEP_SAMPLES = 24_001


def simulate_to_folder(p, duration: float, cfg, out_dir: Path, participant=None, plot: bool = False,
                       reference=None, summary_only: bool = False, keep: int = KEEP_SAMPLES,
                       perturbations=None) -> dict:
    """Simulate (:func:`neuromech.runner.simulate`) straight into ``out_dir`` in bounded memory:
    ``timeseries.csv`` is written chunk by chunk as the run goes (none with ``summary_only``)
    and at most ``keep`` of the latest samples stay in memory.  The summary (and ``run.png``)
    of a run with more samples covers its last ``keep`` samples; it then says so in
    ``summary_window`` and ``distance_m`` is still that of the whole run.  Atomic as
    :func:`write_outputs`; ``perturbations`` as :func:`neuromech.runner.simulate`'s; returns the
    summary."""
    from neuromech.runner import simulate

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"{out_dir} exists and is not a folder")
    hip_x: list[float] = []

    with atomic_folder(out_dir, OUTPUT_FILES) as tmp:
        writer = None if summary_only else TimeseriesWriter(tmp / "timeseries.csv", cfg)
        x_col = None

        def sink(t, X, Y) -> None:
            nonlocal x_col
            if writer is not None:
                writer(t, X, Y)
            if x_col is None:
                from neuromech.walker import state_layout

                x_col = state_layout(cfg).element_names.index("x")
                hip_x.append(float(X[0, x_col]))
            hip_x[1:] = [float(X[-1, x_col])]

        try:
            res = simulate(p, duration, cfg, sink=sink, keep=keep, perturbations=perturbations)
        finally:
            if writer is not None:
                writer.close()
        summary = _write_files(res, tmp, participant, plot, reference)
        if res.t[0] > 0:
            summary["summary_window"] = {
                "from_s": float(res.t[0]), "to_s": float(res.t[-1]), "samples": len(res.t),
                "note": (f"the run recorded more than {keep} samples: its summary covers the last {keep} "
                         "(distance_m, status, cause and time_walked_s the whole run)")}
            if len(hip_x) == 2:
                summary["distance_m"] = hip_x[1] - hip_x[0]
            write_summary(summary, tmp / "summary.json")
    return summary


class TimeseriesWriter:
    """``timeseries.csv`` written piece by piece: call it with ``(t, X, Y)`` rows as they are
    simulated (a :data:`neuromech.recording.Sink`), then :meth:`close`.  The columns and number
    formats of :func:`write_timeseries`."""

    def __init__(self, path: str | Path, cfg) -> None:
        from neuromech.walker import output_layout, state_layout

        L, Y = state_layout(cfg), output_layout()
        names = L.column_names()
        self.keep = [k for k, n in enumerate(names) if not n.startswith("buf_")]
        header = ["time [s]"] + [STATE_COLUMN_RENAMES.get(names[k], names[k]) for k in self.keep] + Y.column_names()
        if len(set(header)) != len(header):
            raise AssertionError(f"duplicate timeseries columns: {sorted({h for h in header if header.count(h) > 1})}")
        self.fmt = ",".join(["%.6g"] + ["%.9g"] * (len(header) - 1))
        self.path = Path(path)
        self.fh = self.path.open("w", newline="")
        csv.writer(self.fh).writerow(header)

    def __call__(self, t, X, Y) -> None:
        import numpy as np

        rows = np.column_stack([t, X[:, self.keep], Y])
        np.savetxt(self.fh, rows, fmt=self.fmt, newline="\r\n")  # csv.writer's line end, as before

    def close(self) -> None:
        self.fh.close()



def write_timeseries(res: SimResult, path: str | Path) -> Path:
    """``path``: CSV with a header row of unique named columns with units (``time [s]``, every
    state but the delay buffers, every output) and one row per recorded sample.  The state's own
    clock (its ``time`` block, the same instants) is the column ``state_time [s]``."""
    w = TimeseriesWriter(path, res.cfg)
    try:
        w(res.t, res.X, res.Y)
    finally:
        w.close()
    return w.path


def write_summary(summary: dict, path: str | Path) -> Path:
    """``path``: the summary as strict JSON (``null``, never NaN)."""
    path = Path(path)
    path.write_text(json.dumps(json_ready(summary), indent=1, allow_nan=False))
    return path


def _num(v, spec: str, unit: str = "") -> str:
    return "n/a" if v is None else f"{v:{spec}}{unit}"


def summary_text(summary: dict) -> str:
    """A short, labelled reading of a summary (:func:`neuromech.metrics.summarize`) for the
    terminal: outcome, gait, stride counts, COT, R and the energy balance, one topic a line.
    ``summary.json`` keeps everything."""
    s = summary
    who = s.get("participant")
    head = f"{who['name']} ({who['body_mass_kg']:g} kg, {who['height_m']:g} m): " if who else ""
    outcome = (f"completed, {s['time_walked_s']:.2f} s walked" if s["status"] == "completed" else
               f"{s['status']} at t = {s['time_walked_s']:.2f} s ({s['cause']})")
    lines = [f"{head}{outcome}, distance {_num(s['distance_m'], '.2f', ' m')}"]
    if s.get("summary_window"):
        w = s["summary_window"]
        lines.append(f"summary over {w['from_s']:.1f}-{w['to_s']:.1f} s (the samples kept in memory)")
    lines.append(f"speed {_num(s['speed_m_s'], '.3f', ' m/s')}, step length {_num(s['step_length_m'], '.3f', ' m')}, "
                 f"stride time {_num(s['stride_time_s'], '.3f', ' s')}, "
                 f"stride length {_num(s['stride_length_m'], '.3f', ' m')}")
    lines.append(f"strides: {s['strides_analysed']} of the right leg analysed (R, energetics), "
                 f"{s['strides_both_legs']} of both legs (stride time, length); heel strikes right "
                 f"{s['heel_strikes_right']}, left {s['heel_strikes_left']}")
    cot = s.get("cot_J_per_N_m") or {}
    names = {"krishnaswamy2011": "Krishnaswamy 2011 (eq. 13)", "umberger2003": "Umberger 2003",
             "bhargava2004": "Bhargava 2004"}
    lines.append("net COT [J/(N m)]: " + ", ".join(f"{names.get(k, k)} {_num(v, '.3f')}" for k, v in cot.items()))
    r = s.get("R")
    if r:
        ref = f" against {s['R_reference']}" if s.get("R_reference") else ""
        groups = {"angles": "angle_", "torques": "torque_", "GRF": "grf_"}
        parts = []
        for label, prefix in groups.items():
            vals = [f"{k[len(prefix):]} {_num(v, '.3f')}" for k, v in r.items() if k.startswith(prefix)]
            if vals:
                parts.append(f"{label} " + ", ".join(vals))
        lines.append(f"R (eq. 14){ref}: " + "; ".join(parts))
    eb = s.get("energy_balance")
    if eb:
        frac = eb.get("residual_fraction")
        lines.append(f"energy balance: residual {_num(eb.get('residual_J_per_stride'), '.2f', ' J')} per stride, "
                     f"{_num(None if frac is None else 100 * frac, '.2f', ' %')} of the gross work")
    td = s.get("tendons")
    if td:
        strains = ", ".join(f"{u} {100 * e:.1f} %" for u, e in td["strain_at_f_max"].items())
        beyond = td["beyond_limit"]
        note = f" -- beyond the {100 * td['limit']:g} % a human tendon survives: {', '.join(beyond)}" if beyond else ""
        lines.append(f"tendon strain at F_max: {strains}{note}")
    if s.get("undefined"):
        lines.append("not computed: " + "; ".join(f"{k} ({v})" for k, v in s["undefined"].items()))
    return "\n".join(lines)


def _write_files(res: SimResult, folder: Path, participant, plot: bool, reference=None) -> dict:
    """``summary.json`` (and ``run.png``) of ``res`` into ``folder``; returns the summary."""
    summary = summarize(res) if reference is None else summarize(res, reference)
    if participant is not None:
        summary["participant"] = json_ready({"name": participant.name, "body_mass_kg": participant.body_mass_kg,
                                             "height_m": participant.height_m})
    write_summary(summary, folder / "summary.json")
    if plot:
        plot_run(res, folder / "run.png")
    return summary
