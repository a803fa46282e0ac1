"""When a search stops: a stage's budget as pymoo ``Termination`` criteria, checked after every
generation, the first one met naming the reason.

* **the paper's rule** (Section II-E): no new optimum for ``stall_generations`` generations
  (:class:`Stall`) -- "new" meaning a feasible non-dominated design of the algorithm's optimum
  (NSGA-II: of the population; CMA-ES: the best so far) that was not in the previous
  generation's; while no design is feasible, a generation counts as new when the smallest
  constraint violation of the population falls;
* the generation and evaluation budgets (pymoo's ``MaximumGenerationTermination``,
  ``MaximumFunctionCallTermination``);
* the wall-time budget (:class:`Reaches` on the run's own clock, summed over its sessions, so a
  resumed run counts the time it already spent, and not its replay);
* a target (:class:`Target`: a walker -- a design whose every trial completed inside the cost's
  speed band, feasible -- whose first objective is at or below it);
* a number of walkers found (:class:`Reaches` on :class:`WalkerLog`).

:class:`StopRules` holds them (in that order) and remembers which one fired; an algorithm that
stops by itself (CMA-ES's own tolerances) forces it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymoo.core.termination import Termination
from pymoo.termination.max_eval import MaximumFunctionCallTermination
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from optim.store import x_hash


@dataclass(frozen=True)
class Budget:
    """A stage's stop rules (module docstring); None: no such rule."""

    stall_generations: int | None = 10
    generations: int | None = 1000
    evaluations: int | None = None
    time_s: float | None = None
    target: float | None = None
    walkers: int | None = None

    def __post_init__(self) -> None:
        for name in ("stall_generations", "generations", "evaluations", "walkers"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"budget {name} = {v}: must be at least 1 (or None: no such rule)")


def optimum_front(algorithm) -> tuple[list[str], float]:
    """Hashes of the feasible non-dominated designs of ``algorithm.opt`` and the smallest
    constraint violation of its population."""
    opt, pop = algorithm.opt, algorithm.pop
    hashes: list[str] = []
    if opt is not None and len(opt):
        feas = np.flatnonzero(opt.get("feas"))
        if feas.size:
            F, X = opt.get("F")[feas], opt.get("X")[feas]
            nd = NonDominatedSorting().do(F, only_non_dominated_front=True) if F.shape[1] > 1 else \
                np.flatnonzero(F[:, 0] == F[:, 0].min())
            hashes = sorted(x_hash(X[k]) for k in nd)
    G = pop.get("G") if pop is not None and len(pop) else None
    cv = np.maximum(G, 0.0).sum(axis=1) if G is not None and G.size else np.zeros(len(pop) if pop is not None else 0)
    return hashes, float(cv.min()) if len(cv) else math.inf


class Stall(Termination):
    """The paper's stop rule (module docstring); ``stall`` counts the generations without a new
    optimum, ``front`` and ``best_cv`` are the last front and the smallest violation so far."""

    def __init__(self, n_gen: int) -> None:
        super().__init__()
        self.n_gen = n_gen
        self.generation = 0
        self.stall = 0
        self.front: list[str] = []
        self.best_cv: float | None = None

    def _update(self, algorithm) -> float:
        front, best_cv = optimum_front(algorithm)
        self.generation += 1
        if self.generation == 1:
            new = True
        elif front:
            new = bool(set(front) - set(self.front))
        else:
            new = self.best_cv is None or best_cv < self.best_cv
        self.stall = 0 if new else self.stall + 1
        self.front = front
        self.best_cv = best_cv if self.best_cv is None else min(best_cv, self.best_cv)
        return self.stall / self.n_gen


class Reaches(Termination):
    """Stop once ``value()`` reaches ``limit``: the run's own elapsed time (s, summed over its
    sessions, its replay not counted) for the time budget, the walkers found for a walker count."""

    def __init__(self, limit: float, value: Callable[[], float]) -> None:
        super().__init__()
        self.limit, self.value = limit, value

    def _update(self, algorithm) -> float:
        return self.value() / self.limit


class Target(Termination):
    """Stop once ``best()`` (the lowest first objective of the walkers found so far, None before
    any) is at or below ``target``."""

    def __init__(self, target: float, best: Callable[[], float | None]) -> None:
        super().__init__()
        self.target, self.best = target, best

    def _update(self, algorithm) -> float:
        best = self.best()
        return 1.0 if best is not None and best <= self.target else 0.0


class WalkerLog:
    """The walkers evaluated so far (a replay counts them again): how many, and the values and
    first objective of the best (lowest first objective)."""

    def __init__(self) -> None:
        self.n = 0
        self.best_f: float | None = None
        self.best_values: dict[str, float] | None = None

    def add(self, rec: dict) -> bool:
        """Count ``rec`` if it is a walker (:func:`is_walker`); True when it is the new best."""
        if not is_walker(rec):
            return False
        self.n += 1
        f = float(rec["F"][0])
        if self.best_f is None or f < self.best_f:
            self.best_f, self.best_values = f, rec.get("values")
            return True
        return False


def is_walker(rec: dict) -> bool:
    """An evaluation record of a walker: every trial completed inside the band, feasible."""
    return bool(rec.get("walker")) and all(v <= 0 for v in rec["G"])


class StopRules(Termination):
    """The stop rules of a :class:`Budget` (module docstring); ``reason`` says which fired."""

    def __init__(self, budget: Budget, clock: Callable[[], float], n_obj: int, walkers: WalkerLog | None = None
                 ) -> None:
        walkers = WalkerLog() if walkers is None else walkers
        super().__init__()
        self.budget = budget
        self.n_obj = n_obj
        self.stall = Stall(budget.stall_generations) if budget.stall_generations else None
        rules: list[tuple[Termination, Callable[[], str]]] = []
        if self.stall is not None:
            what = "new Pareto-optimal solution" if n_obj > 1 else "better design"
            rules.append((self.stall, lambda: f"no {what} for {self.stall.stall} generations"))
        if budget.generations is not None:
            rules.append((MaximumGenerationTermination(budget.generations),
                          lambda: f"generation budget ({budget.generations}) reached"))
        if budget.evaluations is not None:
            rules.append((MaximumFunctionCallTermination(budget.evaluations),
                          lambda: f"evaluation budget ({budget.evaluations}) reached"))
        if budget.time_s is not None:
            rules.append((Reaches(budget.time_s, clock), lambda: f"time budget ({budget.time_s:g} s) reached"))
        if budget.target is not None:
            rules.append((Target(budget.target, lambda: walkers.best_f),
                          lambda: f"target ({budget.target:g}) reached by a walker"))
        if budget.walkers is not None:
            rules.append((Reaches(budget.walkers, lambda: walkers.n), lambda: f"{budget.walkers} walker(s) found"))
        self.rules = rules
        self.reason: str | None = None

    def _update(self, algorithm) -> float:
        progress = [t.update(algorithm) for t, _ in self.rules]
        fired = [why() for (t, why) in self.rules if t.has_terminated()]
        self.reason = fired[0] if fired else None
        return max(progress, default=0.0)

    def stop_reason(self) -> str | None:
        """Why the search stops now (None: it goes on)."""
        if self.force_termination:
            return self.reason or "the algorithm stopped by its own criteria (CMA-ES: tolerances reached)"
        return self.reason if self.has_terminated() else None

    def generations_left(self, generation: int, n_eval: int, pop_size: int) -> int | None:
        """At most this many more generations before a count rule fires (None: no count rule)."""
        b = self.budget
        left = []
        if self.stall is not None:
            left.append(b.stall_generations - self.stall.stall)
        if b.generations is not None:
            left.append(b.generations - generation)
        if b.evaluations is not None:
            left.append(-(-(b.evaluations - n_eval) // max(pop_size, 1)))
        return max(min(left), 0) if left else None
