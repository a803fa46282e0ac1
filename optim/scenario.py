"""A fit's scenario (TOML, as SCONE's scenario files): the participant, the start, where the
evaluations run, and the stages, run in order, each an algorithm with its objectives,
constraints, trials, budget and seed (:class:`optim.algorithms.Stage`).  The first stage starts
from the scenario's start; every later one from the best design of the one before.

Example (every key but ``participant`` -- which ``python -m optim.fit --participant`` may give
instead -- and the stages' ``name``, ``algorithm`` and ``objectives`` optional; relative paths are
relative to the file)::

    participant = "my.toml"       # a participant TOML, a shipped name ("WBDS01", "p01") or "nominal"
    start = "closest"             # the closest shipped walker scaled to the body; "nominal"; or a
                                  # parameter JSON file (scale_start = true: scaled from the body it
                                  # records, "_participant", to this one); "{participant}" in its
                                  # path is the participant's name as given (a TOML: its file stem),
                                  # e.g. "fits/{participant}/optimum.json"
    params = "fixed.json"         # optional {name: value} of non-optimised parameters
    backend = "processes"         # "serial" | "processes" | "dask" (scheduler = "tcp://...")
    workers = 2
    timeout_s = 120.0

    [[stage]]
    name = "walk"                 # its folder in the fit's output folder
    algorithm = "cma"             # "cma" (CMA-ES) | "nsga2" (NSGA-II)
    seed = 1
    pop_size = 16
    sigma = 0.04                  # cma: initial step, unit coordinates
    restarts = 0                  # cma: restarts from the best once its tolerances stop it (0-20)
    duration = 20.0               # s, of every trial without its own
    band = [1.2, 1.35]            # m/s, the speed band the terms and the walker test use
    stride_s = "none"             # the shape penalty's stride range [lo, hi] (s), or "none"
    trials = [{speed = 1.25}, {speed = 1.4}, {speed = 1.3, dt = 0.00025}, {duration = 40.0}]
    # a trial may also be perturbed: push = [[at, duration, fx(, fy)], ...] (s, s, N, N) on the
    # trunk, slope_deg = 2.0, ground = [[x, height], ...] knots (m; e.g. a 2-cm step at 8 m:
    # [[8.0, 0.0], [8.01, 0.02]]) (neuromech.environment): e.g. {push = [[8.0, 0.1, 100.0]]}
    perturb = {sigma = 0.01, n = 2, weight = 0.5}   # optional robustness to the parameters
    combine = "worst"             # or "mean": every trial runs, objectives averaged over them
    [[stage.objectives]]          # one objective: named, weighted terms (optim/terms.py)
    walk = {band = 5.0, cot = 0.1, one_minus_r = 2.0, mechanism = 1.0, shape = 1.0}
    walk_cap = 2.9
    fall = {short = 2.0, fall_band = 1.0, one_minus_r_all = 0.5}
    fall_base = 3.0
    [stage.budget]                # the first rule met stops the stage (optim/stopping.py)
    evaluations = 3000
    target = 0.4
    time_s = 1200.0
    # walkers = 1                 # also: stop once this many walkers are found; "none" switches a
                                  # default rule off (defaults: nsga2 stall 10 and 1,000 generations,
                                  # cma stall 50 and 1,000 generations)

    [[stage]]                     # a continuation: expands to stages hf01 ... hf12, stage k searching
    name = "hf"                   # HF_k in [lo_k, 1.35 lo_k], lo from 7,000 to 200,000 N/m geometrically
    algorithm = "cma"             # (optim.scenario.expand_continuation)
    continuation = {param = "HF_k", from = 7000.0, to = 200000.0, stages = 12, width = 1.35}
    objectives = ["eq12"]
    [stage.budget]
    evaluations = 640

    [[stage]]
    name = "nsga"
    algorithm = "nsga2"
    pop_size = 100
    start_sigma = 0.03            # nsga2: the first generation perturbs the start by this SD
    objectives = ["eq12", "eq14"] # bare term names: weight 1
    constraints = ["staged_band"]
    mechanism_max = 0.2
    shape_weight = 1.0
    [stage.budget]
    stall_generations = 10
    generations = 30

Other stage keys: ``dt`` (s, the step of a trial without its own), ``mechanism_weights`` and
``shape_weights`` (tables overriding the penalties' part weights by name), ``design`` (a table
``{name = [lower, upper]}``: search one of the 28 in narrower bounds, or add another table
parameter, e.g. a control law's gain, to the design; :func:`optim.space.design_scaling`),
``reference`` (a CSV of your own per-cycle angles, docs/reference-data.md: R of eq. 14 is then
measured against it instead of Winter's data; a path relative to the scenario file). A bad file raises
:class:`ScenarioError` naming the field and what is allowed.  :func:`default_scenario` is the
scenario ``python -m optim.fit`` runs without ``--scenario``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from optim.algorithms import ALGORITHMS, Stage
from optim.config import (
    BACKEND_KEYS,
    ConfigError,
    backend_fields,
    budget_field,
    check_fields,
    int_field,
    load_toml,
    number_field,
    participant_field,
    path_field,
)
from optim.cost import Cost, Objective, Perturbation, paper_cost, walk_search_cost
from optim.evaluate import Trial
from optim.search import BackendConfig
from optim.stopping import Budget


class ScenarioError(ConfigError):
    """A scenario that cannot be used; the message names the field."""


TOP_KEYS = ("participant", "start", "scale_start", "params", "stage", *BACKEND_KEYS)
STAGE_KEYS = ("name", "algorithm", "seed", "pop_size", "sigma", "start_sigma", "restarts", "duration", "dt", "band",
              "stride_s", "trials", "perturb", "objectives", "constraints", "mechanism_max", "shape_weight",
              "mechanism_weights", "shape_weights", "budget", "design", "reference", "continuation",
              "combine")
CONTINUATION_KEYS = ("param", "from", "to", "stages", "width")
BUDGET_KEYS = ("stall_generations", "generations", "evaluations", "time_s", "target", "walkers")
TRIAL_KEYS = ("body", "speed", "dt", "duration", "push", "slope_deg", "ground")
#: a stage's budget where its table does not say (NSGA-II: the paper's stall rule; CMA-ES, whose
#: best improves in steps: 50 generations without a better design)
DEFAULT_BUDGETS = {"nsga2": Budget(), "cma": Budget(stall_generations=50)}


@dataclass(frozen=True)
class Scenario:
    """A fit (module docstring).  ``participant``: a shipped name, a participant TOML path, or
    None for the nominal body; ``start``: ``"closest"``, ``"nominal"`` or a parameter JSON path;
    ``params``: a JSON of fixed non-optimised values or None."""

    participant: str | None
    stages: tuple[Stage, ...]
    start: str = "closest"
    params: str | None = None
    backends: BackendConfig = field(default_factory=BackendConfig)
    scale_start: bool = False

    def as_json(self) -> dict:
        """What a resumed fit must match (the stages' budgets and the backends may change)."""
        out = {"participant": self.participant, "start": self.start, "params": self.params,
               "stages": [{"name": s.name, **s.as_json(), "cost": s.cost.as_json()} for s in self.stages]}
        if self.scale_start:  # only when set: the fits written before it resume
            out["scale_start"] = True
        return out


def default_scenario(participant: str | None, workers: int | None = None, backend: str = "processes") -> Scenario:
    """The fit :mod:`optim.fit` runs without a scenario file: from the closest shipped walker
    scaled to the body, (1) ``walk``: CMA-ES on the walk search's cost with the mechanism and
    stance-shape penalties, the worst of initial speeds 1.25 and 1.4 m/s, the half step (0.25
    ms) and a 40-s walk, until a walker costs 0.4 or less (3,000 evaluations, 20 minutes at most); then
    (2) ``nsga``: the paper's NSGA-II (eq. 12, eq. 14, the staged speed band with the mechanism
    limit 0.2) from that walker and perturbations of it, population 100, the paper's stall rule
    (10 generations), 30 generations or 10 minutes at most."""
    walk = walk_search_cost(speeds=(1.25, 1.4), robust_dt=2.5e-4, stride_s=None, extra_trials=(Trial(duration=40.0),),
                            weights={"mechanism": 1.0, "shape": 1.0, "one_minus_r": 2.0, "cot": 0.1})
    stages = (Stage(name="walk", algorithm="cma", cost=walk, seed=1, pop_size=16, sigma=0.04,
                    budget=Budget(stall_generations=None, generations=None, evaluations=3000, time_s=1200.0,
                                  target=0.4)),
              Stage(name="nsga", algorithm="nsga2", cost=paper_cost(mechanism_max=0.2, shape_weight=1.0), seed=1,
                    pop_size=100, start_sigma=0.03,
                    budget=Budget(stall_generations=10, generations=30, time_s=600.0)))
    return Scenario(participant=participant, stages=stages, backends=BackendConfig(backend=backend, workers=workers))


def _objectives(v, where: str) -> tuple[Objective, ...]:
    if not isinstance(v, list):
        raise ScenarioError(f"{where} = {v!r}: must be a list of term names or objective tables")
    out = []
    for j, o in enumerate(v):
        try:
            out.append(Objective.of(o))
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"{where}[{j}]: {exc}") from None
    return tuple(out)


def _pushes(v, where: str) -> tuple[tuple[float, float, float, float], ...]:
    """``[[at, duration, fx], [at, duration, fx, fy], ...]`` (s, s, N, N)."""
    if not isinstance(v, list) or not all(isinstance(u, list) and len(u) in (3, 4) for u in v):
        raise ScenarioError(f"{where} = {v!r}: must be a list of [at, duration, fx] or [at, duration, fx, fy] "
                            "(s, s, N, N)")
    return tuple(tuple(number_field(f"{where}[{i}]", x, -1e5, 1e5) for x in (*u, 0.0)[:4])
                 for i, u in enumerate(v))


def _knots(v, where: str) -> tuple[tuple[float, float], ...]:
    """``[[x, height], ...]`` (m, m) of a ground profile."""
    if not isinstance(v, list) or not all(isinstance(u, list) and len(u) == 2 for u in v):
        raise ScenarioError(f"{where} = {v!r}: must be a list of [x, height] knots (m, m)")
    return tuple(tuple(number_field(f"{where}[{i}]", x, -1e4, 1e4) for x in u) for i, u in enumerate(v))


def _trials(v, base: Path, where: str) -> tuple[Trial, ...]:
    if not isinstance(v, list) or not v or not all(isinstance(t, dict) for t in v):
        raise ScenarioError(f"{where} = {v!r}: must be a non-empty list of tables with fields {list(TRIAL_KEYS)}")
    out = []
    for j, t in enumerate(v):
        w = f"{where}[{j}]"
        check_fields(t, TRIAL_KEYS, w)
        kw: dict = {}
        if "body" in t:
            kw["body"] = participant_field(t["body"], base) or "nominal"
        if "speed" in t:
            kw["speed"] = number_field(f"{w}.speed", t["speed"], 0.5, 2.5)
        if "dt" in t:
            from neuromech.checks import CONFIG_LIMITS

            kw["dt"] = number_field(f"{w}.dt", t["dt"], *CONFIG_LIMITS["dt"])
        if "duration" in t:
            kw["duration"] = number_field(f"{w}.duration", t["duration"], 0.0, 3600.0, lo_open=True)
        if "push" in t:
            kw["pushes"] = _pushes(t["push"], f"{w}.push")
        if "slope_deg" in t:
            kw["slope_deg"] = number_field(f"{w}.slope_deg", t["slope_deg"], -30.0, 30.0)
        if "ground" in t:
            kw["ground"] = _knots(t["ground"], f"{w}.ground")
        trial = Trial(**kw)
        try:
            trial.perturbations()
        except ValueError as e:
            raise ScenarioError(f"{w}: {e}") from None
        out.append(trial)
    return tuple(out)


def _weights(v, where: str, allowed: dict) -> tuple[tuple[str, float], ...]:
    if not isinstance(v, dict) or set(v) - set(allowed):
        raise ScenarioError(f"{where} = {v!r}: must be a table of weights by name, names in {sorted(allowed)}")
    return tuple((k, number_field(f"{where}.{k}", w, 0.0, math.inf)) for k, w in v.items())


def _design(v, where: str) -> tuple[tuple[str, float, float], ...]:
    from optim.space import design_scaling

    if not isinstance(v, dict) or not all(isinstance(b, list) and len(b) == 2 for b in v.values()):
        raise ScenarioError(f"{where} = {v!r}: must be a table {{name = [lower, upper]}}")
    design = tuple((str(k), number_field(f"{where}.{k}", b[0], -math.inf, math.inf),
                    number_field(f"{where}.{k}", b[1], -math.inf, math.inf)) for k, b in v.items())
    try:
        design_scaling(design)
    except ValueError as e:
        raise ScenarioError(f"{where}: {e}") from None
    return design


def expand_continuation(d: dict, i: int) -> list[dict]:
    """A ``[[stage]]`` table with ``continuation = {param, from, to, stages, width}`` as that many
    stages, each from the best of the one before: stage k (``name`` + ``01``, ``02``, ...; seed +
    k) searches ``param`` in ``[lo_k, width lo_k]`` (capped at the table's upper bound), ``lo``
    rising (or falling) geometrically from ``from`` to ``to``, with the rest of the table as given.
    It moves a walker step by step to a parameter value it falls at when set at once (issue 15:
    the hip flexor tendon, 5,279 -> 200,000 N/m).  A table without the key is returned as it is."""
    if not isinstance(d, dict) or "continuation" not in d:
        return [d]
    from neuromech.params import ALL_PARAMS

    where = f"stage[{i}].continuation"
    c = d["continuation"]
    if not isinstance(c, dict):
        raise ScenarioError(f"{where} = {c!r}: must be a table {{param, from, to, stages, width}}")
    check_fields(c, CONTINUATION_KEYS, where)
    if c.get("param") == "body":
        return _body_continuation(d, c, where)
    for key in ("param", "from", "to", "stages"):
        if key not in c:
            raise ScenarioError(f"{where}.{key}: missing")
    table = {p.name: p for p in ALL_PARAMS}
    name = c["param"]
    if name not in table:
        raise ScenarioError(f"{where}.param = {name!r}: not a parameter of the table (neuromech.params)")
    spec = table[name]
    lo0, lo1 = (number_field(f"{where}.{k}", c[k], max(spec.lower, 1e-300), spec.upper) for k in ("from", "to"))
    n = int_field(f"{where}.stages", c["stages"], 1, 100)
    width = number_field(f"{where}.width", c.get("width", 1.35), 1.0 + 1e-9, 100.0)
    out = []
    for k in range(n):
        lo = lo0 * (lo1 / lo0) ** (k / (n - 1)) if n > 1 else lo1
        out.append(_stage_copy(d, k, design={**d.get("design", {}), name: [lo, min(width * lo, spec.upper)]}))
    return out


def _stage_copy(d: dict, k: int, **changes) -> dict:
    """Stage ``k`` (from 0) of a continuation of the ``[[stage]]`` table ``d``: ``d`` without its
    ``continuation``, named ``name`` + ``k + 1`` (two digits), seeded ``seed + k``, with ``changes``."""
    e = {key: v for key, v in d.items() if key != "continuation"}
    e.update(name=f"{d.get('name', 'stage')}{k + 1:02d}", seed=d.get("seed", 0) + k, **changes)
    return e


def _body_continuation(d: dict, c: dict, where: str) -> list[dict]:
    """``continuation = {param = "body", from = BODY, stages = n}``: n stages on bodies blended
    from ``BODY`` (a shipped name or "nominal") to the fit's participant, ``alpha = k / n``, the
    last on the participant's own body."""
    from optim.problem import base_params

    for key in ("from", "stages"):
        if key not in c:
            raise ScenarioError(f"{where}.{key}: missing")
    extra = sorted(set(c) - {"param", "from", "stages"})
    if extra:
        raise ScenarioError(f"{where}: {extra} not allowed with param = 'body' (allowed: from, stages)")
    src = c["from"]
    try:
        if not isinstance(src, str):
            raise ValueError("must be a shipped participant's name or 'nominal'")
        base_params(src)
    except (ValueError, OSError) as e:
        raise ScenarioError(f"{where}.from = {src!r}: {e}") from None
    n = int_field(f"{where}.stages", c["stages"], 1, 100)
    return [_stage_copy(d, k, **({"_body_blend": (src, (k + 1) / n)} if k < n - 1 else {})) for k in range(n)]


def parse_stage(d: dict, base: Path, i: int) -> Stage:
    """One ``[[stage]]`` table (module docstring)."""
    from neuromech.mechanisms import MECHANISM_WEIGHTS, SHAPE_WEIGHTS

    where = f"stage[{i}]"
    if not isinstance(d, dict):
        raise ScenarioError(f"{where}: must be a table")
    blend = d.get("_body_blend")  # set by a body continuation (_body_continuation), not by a file
    d = {k: v for k, v in d.items() if k != "_body_blend"}
    check_fields(d, STAGE_KEYS, where)
    for key in ("name", "algorithm", "objectives"):
        if key not in d:
            raise ScenarioError(f"{where}.{key}: missing")
    name = d["name"]
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", name):
        raise ScenarioError(f"{where}.name = {name!r}: must be 1-40 letters, digits, '_' or '-' (a folder name)")
    if d["algorithm"] not in ALGORITHMS:
        raise ScenarioError(f"{where}.algorithm = {d['algorithm']!r}: allowed values {list(ALGORITHMS)}")
    ckw: dict = {"objectives": _objectives(d["objectives"], f"{where}.objectives")}
    if "constraints" in d:
        ckw["constraints"] = _objectives(d["constraints"], f"{where}.constraints")
    if "trials" in d:
        ckw["trials"] = _trials(d["trials"], base, f"{where}.trials")
    if "dt" in d:  # the step of every trial without its own
        from neuromech.checks import CONFIG_LIMITS

        dt = number_field(f"{where}.dt", d["dt"], *CONFIG_LIMITS["dt"])
        raw = d.get("trials") or [{}]
        ckw["trials"] = tuple(t if "dt" in r else replace(t, dt=dt) for t, r in zip(ckw.get("trials", (Trial(),)), raw))
    if "duration" in d:
        ckw["duration"] = number_field(f"{where}.duration", d["duration"], 0.0, 3600.0, lo_open=True)
    if "band" in d:
        b = d["band"]
        if not (isinstance(b, list) and len(b) == 2):
            raise ScenarioError(f"{where}.band = {b!r}: must be [lower, upper] in m/s")
        lo, hi = (number_field(f"{where}.band", v, 0.0, 5.0) for v in b)
        if not lo < hi:
            raise ScenarioError(f"{where}.band = {b!r}: the lower end must be below the upper")
        ckw["band"] = (lo, hi)
    if "stride_s" in d:
        v = d["stride_s"]
        if v == "none":
            ckw["stride_s"] = None
        elif isinstance(v, list) and len(v) == 2:
            ckw["stride_s"] = tuple(number_field(f"{where}.stride_s", x, 0.1, 5.0) for x in v)
        else:
            raise ScenarioError(f"{where}.stride_s = {v!r}: must be [lower, upper] in s or 'none'")
    if "perturb" in d:
        p = d["perturb"]
        if not isinstance(p, dict) or set(p) != {"sigma", "n", "weight"}:
            raise ScenarioError(f"{where}.perturb = {p!r}: must be a table with sigma, n and weight")
        ckw["perturb"] = Perturbation(sigma=number_field(f"{where}.perturb.sigma", p["sigma"], 0.0, 1.0, lo_open=True),
                                      n=int_field(f"{where}.perturb.n", p["n"], 1, 1000),
                                      weight=number_field(f"{where}.perturb.weight", p["weight"], 0.0, math.inf))
    if "combine" in d:
        from optim.cost import COMBINE

        if d["combine"] not in COMBINE:
            raise ScenarioError(f"{where}.combine = {d['combine']!r}: must be one of {list(COMBINE)}")
        ckw["combine"] = d["combine"]
    if "mechanism_max" in d:
        ckw["mechanism_max"] = number_field(f"{where}.mechanism_max", d["mechanism_max"], 0.0, math.inf)
    if "shape_weight" in d:
        ckw["shape_weight"] = number_field(f"{where}.shape_weight", d["shape_weight"], 0.0, math.inf)
    if "mechanism_weights" in d:
        ckw["mechanism_weights"] = _weights(d["mechanism_weights"], f"{where}.mechanism_weights", MECHANISM_WEIGHTS)
    if "shape_weights" in d:
        ckw["shape_weights"] = _weights(d["shape_weights"], f"{where}.shape_weights", SHAPE_WEIGHTS)
    if "reference" in d:
        from neuromech.reference_data import read_reference_csv

        path = path_field(f"{where}.reference", d["reference"], base, True)
        try:
            read_reference_csv(path)
        except ValueError as e:
            raise ScenarioError(f"{where}.reference: {e}") from None
        ckw["reference"] = str(path)
    kw: dict = {"name": name, "algorithm": d["algorithm"], "cost": Cost(**ckw)}
    if "design" in d:
        kw["design"] = _design(d["design"], f"{where}.design")
    if "seed" in d:
        kw["seed"] = int_field(f"{where}.seed", d["seed"], 0, 2**63 - 1)
    if "pop_size" in d:
        kw["pop_size"] = int_field(f"{where}.pop_size", d["pop_size"], 2, 100000)
    if "sigma" in d:
        kw["sigma"] = number_field(f"{where}.sigma", d["sigma"], 0.0, 1.0, lo_open=True)
    if "restarts" in d:
        if d["algorithm"] != "cma":
            raise ScenarioError(f"{where}.restarts: only a cma stage restarts (this one is {d['algorithm']!r})")
        kw["restarts"] = int_field(f"{where}.restarts", d["restarts"], 0, 20)
    if "start_sigma" in d:
        kw["start_sigma"] = number_field(f"{where}.start_sigma", d["start_sigma"], 0.0, 1.0)
    kw["budget"] = budget_field(d.get("budget", {}), BUDGET_KEYS, f"{where}.budget", DEFAULT_BUDGETS[d["algorithm"]])
    if kw["algorithm"] == "cma" and len(kw["cost"].objectives) != 1:
        raise ScenarioError(f"{where}.objectives: CMA-ES minimises one objective, got {len(kw['cost'].objectives)}")
    if kw["algorithm"] == "cma" and kw["cost"].constraints:
        raise ScenarioError(f"{where}.constraints: CMA-ES takes none (put the terms in its objective)")
    if blend is not None:
        kw["body_blend"] = (str(blend[0]), float(blend[1]))
    return Stage(**kw)


def _participant_name(participant: str | None) -> str:
    """The name ``{participant}`` stands for in a start path: ``"nominal"``, a shipped name as
    given, or a participant TOML's file stem."""
    if participant is None:
        return "nominal"
    return Path(participant).stem if participant.endswith(".toml") else participant


def parse_scenario(doc: dict, base: Path = Path("."), participant: str | None = None,
                   override: bool = False) -> Scenario:
    """A :class:`Scenario` from a parsed TOML document (paths relative to ``base``); with
    ``override``, ``participant`` (already checked) replaces the document's."""
    check_fields(doc, TOP_KEYS)
    if not override:
        if "participant" not in doc:
            raise ScenarioError("participant: missing (a participant TOML, a shipped name or 'nominal')")
        participant = participant_field(doc["participant"], base)
    start = doc.get("start", "closest")
    if isinstance(start, str) and "{participant}" in start:  # one scenario for every participant's own start
        start = start.replace("{participant}", _participant_name(participant))
    if start not in ("closest", "nominal"):
        start = str(path_field("start", start, base, True))
    params = None if "params" not in doc else str(path_field("params", doc["params"], base, True))
    scale_start = doc.get("scale_start", False)
    if not isinstance(scale_start, bool):
        raise ScenarioError(f"scale_start = {scale_start!r}: must be true or false")
    if scale_start and start in ("closest", "nominal"):
        raise ScenarioError(f"scale_start: only for a start file (start = {start!r} is scaled already)")
    stages = doc.get("stage")
    if not isinstance(stages, list) or not stages:
        raise ScenarioError("stage: missing (one or more [[stage]] tables)")
    stages = [e for i, d in enumerate(stages) for e in expand_continuation(d, i)]
    parsed = tuple(parse_stage(d, base, i) for i, d in enumerate(stages))
    names = [s.name for s in parsed]
    if len(set(names)) != len(names):
        raise ScenarioError(f"stage names must differ, got {names}")
    return Scenario(participant=participant, stages=parsed, start=start, params=params,
                    backends=BackendConfig(**backend_fields(doc)), scale_start=scale_start)


def load_scenario(path: str | Path, participant: str | None = None, override: bool = False) -> Scenario:
    """Read and check a scenario TOML file (``participant``, ``override``: :func:`parse_scenario`)."""
    return load_toml(path, "scenario", lambda doc, base: parse_scenario(doc, base, participant, override),
                     ScenarioError)
