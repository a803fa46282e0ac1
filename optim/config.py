"""Run configuration (TOML), validated field by field.

Example ``run.toml`` (every key but ``out`` optional; relative paths are relative to the file)::

    participant = "WBDS01"      # shipped name or number, a participant TOML, or "nominal"
    out = "runs/WBDS01"         # run folder (store.sqlite, results)
    seed = 1                    # same seed, same run, bit for bit
    duration = 20.0             # simulated seconds per evaluation
    dt = 0.0005                 # integrator step, s
    pop_size = 100
    backend = "processes"       # "serial" | "processes" | "dask"
    workers = 2                 # processes backend
    scheduler = "tcp://10.0.0.1:8786"   # dask backend
    timeout_s = 120.0           # a simulation running longer is recorded as "timed_out"
    retries = 2                 # a task whose worker died is retried this often
    params = "fixed.json"       # {name: value} for the non-optimised parameters
    start = "random"            # or a list of parameter JSON files seeding the first generation
    start_sigma = 0.0           # > 0: the rest of the first generation are Gaussian perturbations
                                # of the seeds (SD in the [0, 1] search scale), not random
    mechanism_max = 0.1         # optional mechanism constraint (absent: off, the paper's search):
                                # a band walker whose mechanism measure m = mechanism_penalty +
                                # shape_weight * shape_penalty (neuromech.mechanisms, second half of
                                # the run) exceeds this (>= 0) is infeasible (optim/problem.py)
    shape_weight = 0.0          # >= 0, weight of shape_penalty in m (default 0; m, its two parts
                                # and so this weight are recorded even without mechanism_max)

    [budget]                    # the run stops at the first rule met
    stall_generations = 10      # the paper's rule: no new Pareto-optimal solution for this many
    generations = 1000
    evaluations = 100000
    time_s = 86400.0

A bad file raises :class:`ConfigError` naming the field and the allowed values.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TypeVar

from neuromech.checks import CONFIG_LIMITS
from neuromech.inputs import NOMINAL
from optim.backends import BACKENDS
from optim.stopping import Budget


class ConfigError(ValueError):
    """A run configuration that cannot be used; the message names the field."""


T = TypeVar("T")


@dataclass(frozen=True)
class RunConfig:
    out: Path
    participant: str | None = None
    seed: int = 1
    duration: float = 20.0
    dt: float = 5e-4
    pop_size: int = 100
    backend: str = "processes"
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    scheduler: str | None = None
    timeout_s: float = 120.0
    retries: int = 2
    params: Path | None = None
    start: tuple[Path, ...] = ()          # empty: random initial population
    start_sigma: float = 0.0              # > 0: perturbations of the seeds fill the first generation
    eval_delay_s: float = 0.0
    mechanism_max: float | None = None    # None: no mechanism constraint (the paper's search)
    shape_weight: float = 0.0
    budget: Budget = Budget()
    source: Path | None = None

    def as_json(self) -> dict:
        d = asdict(self)
        return {k: (str(v) if isinstance(v, Path) else [str(s) for s in v] if k == "start" else v)
                for k, v in d.items()}


TOP_KEYS = ("participant", "out", "seed", "duration", "dt", "pop_size", "backend", "workers", "scheduler",
            "timeout_s", "retries", "params", "start", "start_sigma", "eval_delay_s", "mechanism_max",
            "shape_weight", "budget")
BUDGET_KEYS = ("stall_generations", "generations", "evaluations", "time_s")


def int_field(name: str, v, lo: int, hi: int | None = None) -> int:
    """``v`` as an int in ``[lo, hi]``, else ConfigError naming ``name``."""
    if isinstance(v, bool) or not isinstance(v, int) or v < lo or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(f"{name} = {v!r}: must be an integer {rng}")
    return v


def number_field(name: str, v, lo: float, hi: float, lo_open: bool = False) -> float:
    """``v`` as a finite float in ``[lo, hi]`` (``(lo, hi]``), else ConfigError naming ``name``."""
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and \
        (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        rng = f"a finite number {'>' if lo_open else '>='} {lo}" if hi == math.inf else \
            f"a number in {'(' if lo_open else '['}{lo}, {hi}]"
        raise ConfigError(f"{name} = {v!r}: must be {rng}")
    return float(v)


def path_field(name: str, v, base: Path, must_exist: bool) -> Path:
    """``v`` as a path relative to ``base`` (a file that exists, with ``must_exist``)."""
    if not isinstance(v, str) or not v:
        raise ConfigError(f"{name} = {v!r}: must be a file path (string)")
    p = Path(v)
    p = (p if p.is_absolute() else base / p).resolve()
    if must_exist and not p.is_file():
        raise ConfigError(f"{name} = {v!r}: no such file ({p})")
    return p


def participant_field(v, base: Path) -> str | None:
    """A participant: a shipped name or number, a participant TOML (relative to ``base``; made
    absolute) or ``"nominal"`` (None); ConfigError naming ``participant`` otherwise."""
    if isinstance(v, int) and not isinstance(v, bool):
        v = str(v)
    if not isinstance(v, str) or not v:
        raise ConfigError(f"participant = {v!r}: must be a shipped name (e.g. 'WBDS01'), a number, a "
                          "participant TOML file or 'nominal'")
    if v == NOMINAL:
        return None
    from eom.participant import participant_file, shipped_participants

    if v.endswith(".toml"):
        return str(path_field("participant", v, base, True))
    try:
        participant_file(v)
    except (ValueError, FileNotFoundError):
        raise ConfigError(f"participant = {v!r}: not a shipped participant; allowed: "
                          f"{shipped_participants()}, a participant TOML file or 'nominal'") from None
    return v


#: the protocols of a Dask scheduler address
SCHEDULER_PROTOCOLS = ("tcp", "tls", "ws", "wss", "ucx")


def scheduler_address(v: object, name: str = "scheduler") -> str:
    """A Dask scheduler address ``protocol://host:port`` (what ``dask scheduler`` prints:
    protocol in :data:`SCHEDULER_PROTOCOLS`, a host, a port 1-65535); ConfigError naming
    ``name`` otherwise."""
    example = "such as 'tcp://127.0.0.1:8786' (the address 'dask scheduler' prints)"
    if not isinstance(v, str):
        raise ConfigError(f"{name} = {v!r}: must be a Dask scheduler address (a string) {example}")
    proto, sep, rest = v.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or proto not in SCHEDULER_PROTOCOLS:
        raise ConfigError(f"{name} = {v!r}: must be a Dask scheduler address {example}; protocol one of "
                          f"{list(SCHEDULER_PROTOCOLS)}")
    if not colon or not host.strip("[]") or any(c.isspace() or c in "/?#@" for c in host):
        raise ConfigError(f"{name} = {v!r}: must be a Dask scheduler address {example}: a host and a port")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ConfigError(f"{name} = {v!r}: the port must be a number 1-65535, as in 'tcp://127.0.0.1:8786'")
    return v


#: the fields of where evaluations run (:class:`optim.search.BackendConfig`)
BACKEND_KEYS = ("backend", "workers", "scheduler", "timeout_s", "retries")


def backend_fields(doc: dict) -> dict:
    """The checked :data:`BACKEND_KEYS` fields of ``doc``."""
    kw: dict = {}
    if "backend" in doc:
        if doc["backend"] not in BACKENDS:
            raise ConfigError(f"backend = {doc['backend']!r}: allowed values {list(BACKENDS)}")
        kw["backend"] = doc["backend"]
    if "workers" in doc:
        kw["workers"] = int_field("workers", doc["workers"], 1, 4096)
    if "scheduler" in doc:
        kw["scheduler"] = scheduler_address(doc["scheduler"])
    if kw.get("backend") == "dask" and not kw.get("scheduler"):
        raise ConfigError("scheduler: missing; backend 'dask' needs a scheduler address such as "
                          "'tcp://127.0.0.1:8786'")
    if "timeout_s" in doc:
        kw["timeout_s"] = number_field("timeout_s", doc["timeout_s"], 0.0, 86400.0, lo_open=True)
    if "retries" in doc:
        kw["retries"] = int_field("retries", doc["retries"], 0, 100)
    return kw


def budget_field(b, allowed: tuple[str, ...], where: str = "budget", default: Budget | None = None) -> Budget:
    """A :class:`optim.stopping.Budget` from its table ``b`` (fields ``allowed``; ``"none"``
    switches a rule of ``default`` off)."""
    if not isinstance(b, dict):
        raise ConfigError(f"{where} = {b!r}: must be a table with fields {list(allowed)}")
    check_fields(b, allowed, where)
    bk: dict = {k: None for k, v in b.items() if v == "none"}
    for name in ("stall_generations", "generations", "evaluations", "walkers"):
        if name in b and name not in bk:
            bk[name] = int_field(f"{where}.{name}", b[name], 1)
    if "time_s" in b and "time_s" not in bk:
        bk["time_s"] = number_field(f"{where}.time_s", b["time_s"], 0.0, 1e9, lo_open=True)
    if "target" in b and "target" not in bk:
        bk["target"] = number_field(f"{where}.target", b["target"], -math.inf, math.inf)
    return replace(default or Budget(), **bk)


def parse_config(doc: dict, base: Path = Path("."), source: Path | None = None) -> RunConfig:
    """A :class:`RunConfig` from a parsed TOML document (paths relative to ``base``)."""
    check_fields(doc, TOP_KEYS)
    if "out" not in doc:
        raise ConfigError("out: missing (the run folder, a path)")
    kw: dict = {"out": path_field("out", doc["out"], base, False), "source": source}
    if "participant" in doc:
        kw["participant"] = participant_field(doc["participant"], base)
    if "seed" in doc:
        kw["seed"] = int_field("seed", doc["seed"], 0, 2**63 - 1)
    if "duration" in doc:
        kw["duration"] = number_field("duration", doc["duration"], 0.0, 3600.0, lo_open=True)
    if "dt" in doc:
        kw["dt"] = number_field("dt", doc["dt"], *CONFIG_LIMITS["dt"])
        from neuromech.walker import SimConfig

        try:
            SimConfig(dt=kw["dt"])
        except ValueError as exc:
            raise ConfigError(f"dt = {kw['dt']!r}: {exc}") from None
    if "pop_size" in doc:
        kw["pop_size"] = int_field("pop_size", doc["pop_size"], 2, 100000)
    kw.update(backend_fields(doc))
    if "params" in doc:
        kw["params"] = path_field("params", doc["params"], base, True)
    if "start" in doc:
        v = doc["start"]
        if v == "random":
            kw["start"] = ()
        elif isinstance(v, list) and v and all(isinstance(s, str) for s in v):
            kw["start"] = tuple(path_field("start", s, base, True) for s in v)
        else:
            raise ConfigError(f"start = {v!r}: allowed values 'random' or a non-empty list of parameter JSON files")
    if "start_sigma" in doc:
        kw["start_sigma"] = number_field("start_sigma", doc["start_sigma"], 0.0, 1.0)
        if kw["start_sigma"] > 0 and not kw.get("start"):
            raise ConfigError("start_sigma > 0: allowed only with start = a list of parameter JSON files to perturb")
    if "eval_delay_s" in doc:
        kw["eval_delay_s"] = number_field("eval_delay_s", doc["eval_delay_s"], 0.0, 60.0)
    for name in ("mechanism_max", "shape_weight"):
        if name in doc:
            kw[name] = number_field(name, doc[name], 0.0, math.inf)
    if "budget" in doc:
        kw["budget"] = budget_field(doc["budget"], BUDGET_KEYS)
    if kw.get("start") and len(kw["start"]) > kw.get("pop_size", RunConfig.pop_size):
        raise ConfigError(f"start: {len(kw['start'])} files for pop_size = {kw.get('pop_size', RunConfig.pop_size)}; "
                          "at most pop_size allowed")
    return RunConfig(**kw)


def check_fields(d: dict, allowed: tuple[str, ...], where: str = "") -> None:
    """ConfigError naming the fields of table ``d`` (``where``: its name) that are not ``allowed``."""
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        named = [f"{where}.{u}" for u in unknown] if where else unknown
        raise ConfigError(f"unknown field(s) {named}; allowed fields{f' in [{where}]' if where else ''}: "
                          f"{list(allowed)}")


def load_toml(path: str | Path, what: str, parse: Callable[[dict, Path], T], error: type[ConfigError] = ConfigError
              ) -> T:
    """``parse(document, folder)`` of a TOML file; ``error`` prefixed with the file for a missing
    or invalid file or a field ``parse`` refuses."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a {what} file") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a {what} file: not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} file: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{path}: invalid TOML: nested too deeply") from None
    try:
        return parse(doc, path.parent)
    except ConfigError as exc:
        raise error(f"{path}: {exc}") from None


def load_config(path: str | Path) -> RunConfig:
    """Read and validate a run configuration TOML file."""
    return load_toml(path, "configuration", lambda doc, base: parse_config(doc, base, Path(path)))
