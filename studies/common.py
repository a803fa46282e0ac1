"""Shared machinery of the study scripts: committed results, one re-simulation per participant,
tables (CSV, Markdown, JSON) with mean ± SD across participants, placeholder figures.

A participant's results live in ``<results>/<participant>/`` as :mod:`optim.results` writes
them: ``optimum.json`` (the parameters of the paper's optimum), ``front.csv``, ``archive.csv``
(every band walker, for Fig. 3) and ``run.json``.  :class:`Study` reads them and re-simulates
each optimum once (default 20 s, the paper's and the optimiser's duration), caching the record
and its :func:`neuromech.metrics.summarize` for every script of the same run.

Every number a table shows comes from those files or from that re-simulation: a participant
whose results are missing or unreadable, or whose optimum does not walk the whole duration
(falls, blows up, cannot start, times out), appears with ``n/a`` (JSON null) and the reason,
and is left out of the mean ± SD (whose ``n`` says how many participants entered).  The
participants' measured body data (Table I) and the human reference values come from the
shipped data sets (:mod:`studies.reference`), never from a model run.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: the nine WBDS participants of the study (eom/participants/WBDS*.toml)
PARTICIPANTS: tuple[str, ...] = ("WBDS01", "WBDS04", "WBDS05", "WBDS06", "WBDS11", "WBDS18", "WBDS19", "WBDS20",
                                 "WBDS22")
#: simulated time of the re-simulation (s): the paper's (and the optimiser's) 20 s
DURATION = 20.0
#: the results files of a participant (optim/results.py)
RESULT_FILES = ("optimum.json", "front.csv", "archive.csv", "run.json")
NA = "n/a"


# ----------------------------------------------------------------------------- participants


def body_vector(name: str) -> np.ndarray:
    """Body parameters of a participant: a shipped name (``"WBDS01"``), a participant TOML, or
    ``"nominal"`` (the 80 kg nominal body), as ``--participant`` reads them
    (:func:`neuromech.inputs.load_body`)."""
    from eom.params import nominal_body_params
    from eom.participant import body_params
    from neuromech.inputs import load_body

    body = load_body(name)
    return nominal_body_params() if body is None else body_params(body)


@dataclass
class Entry:
    """One participant's committed results and the re-simulation of its optimum.

    ``state``: ``"missing"`` (no results folder or no ``optimum.json``), ``"invalid"`` (a file
    or the participant cannot be read), ``"not_walking"`` (the optimum does not walk the whole
    duration) or ``"walks"``; ``reason`` says why for every state but ``"walks"``.
    """

    name: str
    folder: Path
    state: str = "missing"
    reason: str | None = None
    run: dict | None = None                 #: run.json
    archive: list[dict] | None = None       #: archive.csv rows (floats / None)
    front: list[dict] | None = None         #: front.csv rows
    file_notes: dict[str, str] = field(default_factory=dict)   #: file -> why it could not be used
    optimum_values: dict[str, float] | None = None              #: optimum.json as stored
    params: np.ndarray | None = None        #: the full parameter vector simulated
    res: object | None = None               #: neuromech.runner.SimResult
    summary: dict | None = None             #: neuromech.metrics.summarize(res)
    sim_wall_s: float = 0.0

    @property
    def walks(self) -> bool:
        return self.state == "walks"

    def status_line(self) -> str:
        if self.walks:
            s = self.summary
            return (f"walks {s['time_walked_s']:g} s, {fmt_num(s['speed_m_s'], '.3f')} m/s, "
                    f"{s['strides_analysed']} right-leg strides analysed ({s.get('strides_both_legs')} of both "
                    "legs for stride time and length)")
        return f"{self.state.replace('_', ' ')}: {self.reason}"


def _read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        d = {}
        for k, v in r.items():
            if v is None or v == "":
                d[k] = None
                continue
            try:
                d[k] = float(v)
            except ValueError:
                d[k] = v
        out.append(d)
    return out


class Study:
    """The committed results of ``participants`` under ``results``, each optimum re-simulated
    once for ``duration`` s (lazily, cached); ``log`` receives one line per simulation."""

    def __init__(self, results: str | Path = "results", participants: Sequence[str] = PARTICIPANTS,
                 duration: float = DURATION, timeout: float | None = 600.0,
                 log: Callable[[str], None] | None = print) -> None:
        self.results = Path(results)
        self.participants = tuple(participants)
        if not self.participants:
            raise ValueError("participants: at least one is needed")
        if len(set(self.participants)) != len(self.participants):
            raise ValueError(f"participants: repeated names in {list(self.participants)}")
        if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration: must be a positive number of seconds, got {duration!r}")
        self.duration = float(duration)
        self.timeout = timeout
        self.log = log or (lambda s: None)
        self._entries: dict[str, Entry] = {}
        self._cache: dict[str, object] = {}

    # -- entries
    def entry(self, name: str) -> Entry:
        if name not in self._entries:
            self._entries[name] = self._load(name)
        return self._entries[name]

    def entries(self) -> list[Entry]:
        return [self.entry(n) for n in self.participants]

    def walkers(self) -> list[Entry]:
        return [e for e in self.entries() if e.walks]

    def cached(self, key: str, fn: Callable[[], object]) -> object:
        """``fn()`` once per study (e.g. Table IV's solves, shared by the scripts of a run)."""
        if key not in self._cache:
            self._cache[key] = fn()
        return self._cache[key]

    def _load(self, name: str) -> Entry:
        e = Entry(name=name, folder=self.results / name)
        self.read_files(e)
        if e.state == "walks":          # files read; now simulate
            self._simulate(e)
        self.log(f"  {name}: {e.status_line()}" + (f" [{e.sim_wall_s:.1f} s]" if e.res is not None else ""))
        return e

    def read_files(self, e: Entry) -> None:
        """Read ``e``'s committed files (no simulation); sets its state and reason."""
        if not e.folder.is_dir():
            e.state, e.reason = "missing", f"no results folder {e.folder}"
            return
        run = e.folder / "run.json"
        if run.is_file():
            try:
                e.run = json.loads(run.read_text(encoding="utf-8"))
                if not isinstance(e.run, dict):
                    raise ValueError("not a JSON object")
            except (ValueError, OSError) as exc:
                e.run, e.file_notes["run.json"] = None, f"{run}: unreadable ({exc})"
        else:
            e.file_notes["run.json"] = f"{run} missing"
        for fname, attr in (("archive.csv", "archive"), ("front.csv", "front")):
            path = e.folder / fname
            if not path.is_file():
                e.file_notes[fname] = f"{path} missing"
                continue
            try:
                setattr(e, attr, _read_csv(path))
            except (ValueError, OSError, csv.Error) as exc:
                e.file_notes[fname] = f"{path}: unreadable ({exc})"
        opt = e.folder / "optimum.json"
        if not opt.is_file():
            why = ""
            if e.run is not None and e.run.get("optimum") is None and e.run.get("optimum_rule"):
                why = f" (run.json: {e.run['optimum_rule']})"
            e.state, e.reason = "missing", f"{opt} missing{why}"
            return
        from neuromech.inputs import load_params

        try:
            body = body_vector(e.name)
        except (ValueError, FileNotFoundError, OSError) as exc:
            e.state, e.reason = "invalid", f"participant {e.name!r}: {exc}"
            return
        try:
            e.params = load_params(opt, body)
            e.optimum_values = {str(k): float(v) for k, v in json.loads(opt.read_text(encoding="utf-8")).items()
                                if not str(k).startswith("_")}  # "_participant": the recorded body
        except (ValueError, OSError) as exc:
            e.state, e.reason = "invalid", str(exc)
            return
        e.state = "walks"

    def sim_config(self, e: Entry):
        """The walker configuration of the optimisation (run.json ``config.dt``; default step
        otherwise), recording every 5 ms."""
        from neuromech.walker import SimConfig

        dt = None
        if e.run and isinstance(e.run.get("config"), dict):
            dt = e.run["config"].get("dt")
        if not isinstance(dt, int | float) or dt == SimConfig().dt:
            return SimConfig()
        return SimConfig(dt=float(dt), substeps=max(1, round(0.005 / float(dt))))

    def _simulate(self, e: Entry) -> None:
        from neuromech.metrics import summarize
        from neuromech.runner import simulate

        t0 = time.perf_counter()
        try:
            e.res = simulate(e.params, self.duration, cfg=self.sim_config(e), timeout=self.timeout)
        except ValueError as exc:          # e.g. a run.json step the walker does not accept
            e.state, e.reason = "invalid", f"cannot simulate: {exc}"
            return
        e.summary = summarize(e.res)
        e.sim_wall_s = time.perf_counter() - t0
        if e.res.status != "completed":
            e.state = "not_walking"
            e.reason = (f"the optimum does not walk: {e.res.status} at {e.res.t_end:.2f} s of {self.duration:g} s"
                        + (f" ({e.res.cause})" if e.res.cause else ""))


# ----------------------------------------------------------------------------- values


def dig(d, *path):
    """``d[p0][p1]...`` or None where any level is missing or None."""
    for p in path:
        if d is None:
            return None
        try:
            d = d[p]
        except (KeyError, IndexError, TypeError):
            return None
    return d


def number(v) -> float | None:
    """A finite float, else None."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def summary_value(e: Entry, *path, section: str | None = None) -> tuple[float | None, str | None]:
    """``(value, reason)`` of a summary field of a participant: the value for a walker, else
    None and why (the participant's state, or the summary's ``undefined`` entry)."""
    if not e.walks:
        return None, e.reason
    v = number(dig(e.summary, *path))
    if v is not None:
        return v, None
    und = e.summary.get("undefined") or {}
    for key in (section, path[0], *(f"cot_{p}" for p in path[1:2])):
        if key and key in und:
            return None, f"{key}: {und[key]}"
    hs = e.summary.get("heel_strikes_right", 0)
    extra = f" ({hs} right heel strikes in {e.summary.get('time_walked_s')} s)" if hs < 3 else ""
    return None, f"{'/'.join(map(str, path))} not defined for this run{extra}"


def mean_sd(values: Sequence[float | None]) -> tuple[float | None, float | None, int]:
    """Mean, sample SD (ddof 1; None for n < 2) and n of the numbers among ``values``."""
    v = [x for x in (number(x) for x in values) if x is not None]
    if not v:
        return None, None, 0
    sd = float(np.std(v, ddof=1)) if len(v) > 1 else None
    return float(np.mean(v)), sd, len(v)


def fmt_num(v, spec: str = ".3g") -> str:
    v = number(v)
    if v is None:
        return NA
    if spec.endswith("d"):          # counts: integers as such, a mean of counts with 3 digits
        return str(int(v)) if v == int(v) else format(v, ".3g")
    return format(v, spec)


def fmt_mean_sd(m, s, n, spec: str = ".3g") -> str:
    if m is None:
        return f"{NA} (n = 0)"
    return f"{fmt_num(m, spec)} ± {fmt_num(s, spec)} (n = {n})"


# ----------------------------------------------------------------------------- tables


@dataclass(frozen=True)
class Col:
    key: str
    header: str
    fmt: str = ".3g"       #: format spec for numbers (Markdown)
    aggregate: bool = True  #: include in the mean ± SD row


@dataclass
class Table:
    """A table: rows (``{"label", "values": {key: number|str|None}, "note"}``), the mean ± SD
    over rows of numeric columns (``aggregate``), reference rows (human / paper values as text,
    ``{label: {key: text}}``) and notes.  :meth:`write` gives ``<name>.csv``, ``.md`` and
    ``.json``."""

    name: str
    title: str
    columns: list[Col]
    label_header: str = "participant"
    rows: list[dict] = field(default_factory=list)
    reference: dict[str, dict[str, str]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    aggregate: bool = True

    def add(self, label: str, values: Mapping[str, object], note: str | None = None) -> None:
        self.rows.append({"label": label, "values": dict(values), "note": note})

    def stats(self) -> dict[str, dict]:
        if not self.aggregate:
            return {}
        out = {}
        for c in self.columns:
            if c.aggregate:
                m, s, n = mean_sd([r["values"].get(c.key) for r in self.rows])
                out[c.key] = {"mean": m, "sd": s, "n": n}
        return out

    def _cell(self, c: Col, v) -> str:
        if v is None:
            return NA
        if isinstance(v, str):
            return v
        if isinstance(v, bool):
            return str(v)
        if isinstance(v, int) and c.fmt.endswith("g"):
            return str(v)
        return fmt_num(v, c.fmt)

    def markdown(self) -> str:
        cols = self.columns
        header = [self.label_header, *(c.header for c in cols), "note"]
        lines = [f"### {self.title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * (len(cols) + 2)]
        for r in self.rows:
            cells = [self._cell(c, r["values"].get(c.key)) for c in cols]
            lines.append("| " + " | ".join([r["label"], *cells, _md(r["note"] or "")]) + " |")
        st = self.stats()
        if st:
            cells = [fmt_mean_sd(st[c.key]["mean"], st[c.key]["sd"], st[c.key]["n"], c.fmt) if c.key in st else ""
                     for c in cols]
            lines.append("| " + " | ".join(["**mean ± SD**", *cells, "over participants with a value"]) + " |")
        for label, vals in self.reference.items():
            lines.append("| " + " | ".join([f"*{label}*", *(_md(vals.get(c.key, "")) for c in cols), ""]) + " |")
        if self.notes:
            lines += [""] + [f"- {_md(n)}" for n in self.notes]
        return "\n".join(lines) + "\n"

    def write(self, out: str | Path) -> list[Path]:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / f"{self.name}.{ext}" for ext in ("csv", "md", "json")]
        st = self.stats()
        with paths[0].open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([self.label_header, *(c.key for c in self.columns), "note"])
            for r in self.rows:
                w.writerow([r["label"], *(_csv(r["values"].get(c.key)) for c in self.columns), r["note"] or ""])
            if st:
                for stat in ("mean", "sd", "n"):
                    w.writerow([stat, *(_csv(st[c.key][stat]) if c.key in st else "" for c in self.columns),
                                "over participants with a value"])
            for label, vals in self.reference.items():
                w.writerow([label, *(vals.get(c.key, "") for c in self.columns), ""])
        paths[1].write_text(self.markdown(), encoding="utf-8")
        doc = {"title": self.title, "label": self.label_header,
               "columns": [{"key": c.key, "header": c.header} for c in self.columns],
               "rows": [{"label": r["label"], "values": {c.key: _json(r["values"].get(c.key)) for c in self.columns},
                         "note": r["note"]} for r in self.rows],
               "mean_sd": st, "reference": self.reference, "notes": self.notes}
        paths[2].write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
        return paths


def _md(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _csv(v) -> str:
    if v is None:
        return NA
    if isinstance(v, float):
        return NA if not math.isfinite(v) else f"{v:.10g}"
    return str(v)


def _json(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, np.floating | np.integer):
        return _json(v.item())
    return v


def participant_table(study: Study, name: str, title: str, columns: list[Col],
                      values: Callable[[Entry], Mapping[str, tuple[float | None, str | None]]],
                      reference: dict | None = None, notes: Sequence[str] = ()) -> Table:
    """A table with one row per participant; ``values(entry)`` gives ``{key: (value, reason)}``.
    A row's note is the participant's reason (not walking, missing) or the distinct reasons of
    its undefined values."""
    t = Table(name=name, title=title, columns=columns, reference=dict(reference or {}), notes=list(notes))
    for e in study.entries():
        vals = values(e)
        reasons = [] if e.walks else [e.reason]
        for k in (c.key for c in columns):
            v, why = vals.get(k, (None, None))
            if v is None and why and why not in reasons:
                reasons.append(why)
        t.add(e.name, {k: v for k, (v, _) in vals.items()}, "; ".join(r for r in reasons if r) or None)
    walking = sum(e.walks for e in study.entries())
    t.notes.insert(0, f"{walking} of {len(study.participants)} participants' optima walk the {study.duration:g} s "
                      f"re-simulation; the others are n/a (the note says why) and are not in the mean ± SD.")
    return t


# ----------------------------------------------------------------------------- figures


def placeholder_png(path: str | Path, title: str, lines: Sequence[str]) -> Path:
    """A PNG that says why a figure could not be drawn (one line per participant)."""
    from neuromech.figures import pyplot

    plt = pyplot()
    fig = plt.figure(figsize=(9, 1.2 + 0.28 * max(1, len(lines))))
    fig.text(0.02, 0.95, title, va="top", fontsize=12, weight="bold")
    fig.text(0.02, 0.95 - 0.5 / fig.get_figheight(), "\n".join(lines) or "(no participants)", va="top",
             fontsize=8, family="monospace")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def cycles(e: Entry, study: Study | None = None) -> tuple[dict | None, str | None]:
    """``(cycle statistics of neuromech.figures.cycle_data, reason)`` over the analysed strides
    (cached in ``study`` when given)."""
    if not e.walks:
        return None, e.reason
    if study is not None:
        return study.cached(f"cycles:{e.name}", lambda: cycles(e))
    from neuromech.figures import cycle_data
    from neuromech.metrics import analysed_strides, gait_events, valid_part

    v = valid_part(e.res)  # the samples and right heel strikes summarize analyses
    hs = analysed_strides(gait_events(v)["r"].heel_strike)
    if len(hs) < 2:
        return None, f"{len(hs)} right heel strike(s) analysed, a gait cycle needs two"
    return cycle_data(v, hs), None


# ----------------------------------------------------------------------------- command line


def parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The study scripts' parser (:class:`neuromech.cli.Parser`: one-line usage errors)."""
    from neuromech.cli import Parser

    ap = Parser(prog=prog, description=description, formatter_class=argparse.HelpFormatter)
    ap.add_argument("--results", default="results", help="results folder with one sub-folder per participant")
    ap.add_argument("--out", default="studies_out", help="output folder for the tables and figures")
    ap.add_argument("--duration", default=str(DURATION), help="re-simulation of each optimum, s, in (0, 3600]")
    ap.add_argument("--participants", default=",".join(PARTICIPANTS),
                    help="comma-separated participant names (default: the nine WBDS participants)")
    ap.add_argument("--timeout", default="600", help="wall-clock limit per simulation, s, in (0, 1e6]")
    return ap


def check_args(args: argparse.Namespace) -> argparse.Namespace:
    """The study arguments checked (``--results`` an existing folder, ``--out`` a writable one,
    ``--duration`` and ``--timeout`` in range, each of ``--participants`` shipped or a
    sub-folder of ``--results``), numbers converted; :class:`neuromech.cli.UsageError` otherwise."""
    from neuromech.cli import UsageError, existing_folder, number, output_folder

    results = existing_folder("--results", args.results, "results folder")
    output_folder("--out", args.out)
    args.duration = number("--duration", args.duration, 0.0, 3600.0, lo_open=True, unit="s")
    args.timeout = number("--timeout", args.timeout, 0.0, 1e6, lo_open=True, unit="s")
    names = [n.strip() for n in str(args.participants).split(",") if n.strip()]
    bad = [n for n in names if n not in PARTICIPANTS and not (results / n).is_dir()]
    if bad or not names:
        raise UsageError(f"--participants: unknown {bad or repr(args.participants)}; allowed: "
                         f"{', '.join(PARTICIPANTS)} or a sub-folder of --results")
    return args


def parse(ap: argparse.ArgumentParser, argv) -> argparse.Namespace | int:
    """Parsed and checked arguments (:func:`check_args`), or the exit status: 2 after one line
    ``<prog>: error: ...`` for a bad argument, 0 for --help -- so that every ``main(argv)``
    returns an int instead of raising SystemExit."""
    from neuromech.cli import run

    got: list = []
    status = run(ap.prog, lambda: got.append(check_args(ap.parse_args(argv))))
    return got[0] if got else status


def study_from_args(args, log=print) -> Study:
    names = [s.strip() for s in str(args.participants).split(",") if s.strip()]
    return Study(args.results, names, duration=args.duration, timeout=args.timeout, log=log)


def script_main(prog: str, description: str, build: Callable[[Study, Path], list[Path]],
                argv: Sequence[str] | None) -> int:
    """Entry point of one study script: parse, build, print the files written.  Exit status 2
    on bad arguments, 0 otherwise (missing participants are reported in the files)."""
    ap = parser(prog, description)
    args = parse(ap, argv)
    if isinstance(args, int):
        return args
    try:
        study = study_from_args(args)
    except ValueError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    t0 = time.perf_counter()
    paths = build(study, out)
    print(f"{prog}: wrote {', '.join(str(p) for p in paths)} ({time.perf_counter() - t0:.1f} s)")
    return 0
