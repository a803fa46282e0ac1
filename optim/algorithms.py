"""The search algorithms of a stage, both pymoo algorithms on the one problem
(:class:`optim.problem.WalkingProblem`) and driven alike by :mod:`optim.search`:

* ``nsga2``: pymoo's ``NSGA2`` (population ``pop_size``, SBX crossover and polynomial
  mutation, pymoo's defaults), the paper's algorithm.  Start: pymoo's random initial population
  (the paper's), or seeded: the start designs, the rest of the first generation perturbations of
  them (``start_sigma`` > 0, SD in unit coordinates) or uniform random, drawn from the seed;
* ``cma``: pymoo's ``CMAES`` (the ``cma`` package; population ``pop_size``, initial step
  ``sigma`` in unit coordinates, bounds the unit cube), the walk search's algorithm.  Start: the
  first start design (its first generation evaluates it alone).

A :class:`Stage` is one algorithm with its cost, budget and seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from optim.cost import Cost, paper_cost
from optim.stopping import Budget

ALGORITHMS: tuple[str, ...] = ("nsga2", "cma")


@dataclass(frozen=True)
class Stage:
    """One search: ``algorithm`` (:data:`ALGORITHMS`) on ``cost`` within ``budget``, seeded by
    ``seed``; ``pop_size``; ``sigma`` (cma: initial step, unit coordinates); ``start_sigma``
    (nsga2: SD of the perturbations of the start designs that fill the first generation; 0:
    uniform random); ``restarts`` (cma: IPOP restarts from the best design so far, each with twice
    the population, once CMA-ES's own tolerances stop it); ``design``: the design space's changes
    to the paper's 28 parameters."""

    name: str = "nsga2"
    algorithm: str = "nsga2"
    cost: Cost = field(default_factory=paper_cost)
    budget: Budget = Budget()
    seed: int = 1
    pop_size: int = 100
    sigma: float = 0.04
    start_sigma: float = 0.0
    restarts: int = 0  #: cma: restarts from the best after its own tolerances stop it (pop doubled each)
    design: tuple[tuple[str, float, float], ...] = ()  #: :func:`optim.space.design_scaling`
    #: a body on the way to the participant's: ``(from_body, alpha)``, the body parameters
    #: ``(1 - alpha) from + alpha participant`` (:func:`optim.fit.blended_body`); None: the participant's
    body_blend: tuple[str, float] | None = None

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm = {self.algorithm!r} is not allowed; allowed: {list(ALGORITHMS)}")

    def as_json(self) -> dict:
        """What a resume must match (the budget may change)."""
        return {"algorithm": self.algorithm, "seed": self.seed, "pop_size": self.pop_size,
                **({"sigma": self.sigma, **({"restarts": self.restarts} if self.restarts else {})}
                   if self.algorithm == "cma" else {"start_sigma": self.start_sigma}),
                **({"body_blend": list(self.body_blend)} if self.body_blend else {})}


def initial_population(stage: Stage, problem, starts: list[np.ndarray]):
    """NSGA-II's first generation (module docstring): a pymoo sampling or an array of designs."""
    from pymoo.operators.sampling.rnd import FloatRandomSampling

    if not starts:
        return FloatRandomSampling()
    seeded = np.array(starts, float)
    rng = np.random.default_rng([stage.seed, 1])
    n_rand = stage.pop_size - len(seeded)
    if n_rand <= 0:
        return seeded[: stage.pop_size]
    if stage.start_sigma > 0:  # perturbations of the seeds, in turn, clipped to the bounds
        base = np.array([seeded[i % len(seeded)] for i in range(n_rand)]).reshape(n_rand, problem.n_var)
        noise = rng.normal(0.0, stage.start_sigma, (n_rand, problem.n_var)) * (problem.xu - problem.xl)
        rand = np.clip(base + noise, problem.xl, problem.xu)
    else:
        rand = problem.xl + rng.random((n_rand, problem.n_var)) * (problem.xu - problem.xl)
    return np.vstack([seeded, rand])


def make_algorithm(stage: Stage, problem, starts: list[np.ndarray]):
    """The pymoo algorithm of ``stage`` on ``problem``, started from the designs ``starts``."""
    if stage.algorithm == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(pop_size=stage.pop_size, sampling=initial_population(stage, problem, starts),
                     eliminate_duplicates=True)
    from pymoo.algorithms.soo.nonconvex.cmaes import CMAES

    if problem.n_obj != 1:
        raise ValueError(f"stage {stage.name!r}: CMA-ES minimises one objective, the cost has {problem.n_obj}")
    x0 = np.asarray(starts[0], float) if starts else np.full(problem.n_var, 0.5)
    if stage.restarts:
        return CMAES(x0=x0, sigma=stage.sigma, pop_size=stage.pop_size, restarts=stage.restarts,
                     restart_from_best=True, incpopsize=2)
    return CMAES(x0=x0, sigma=stage.sigma, pop_size=stage.pop_size)
