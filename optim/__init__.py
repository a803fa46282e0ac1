"""The search over the walker's 28 optimisation parameters (Endo & Herr 2014, Section II-E), one
layer for every algorithm:

* :mod:`optim.space` -- the design space: the unit cube, log-scaled where the bounds span a decade,
  adoption of widened bounds, perturbations;
* :mod:`optim.evaluate` -- ``evaluate(p, duration, cfg) -> Metrics`` and one trial's ``Run``, pure;
* :mod:`optim.terms` -- the named terms a cost is built from (registered with ``@term``);
* :mod:`optim.objectives` -- the paper's eq. 12, eq. 14 and staged speed-band constraint;
* :mod:`optim.cost` -- the cost description: weighted terms, robustness trials, perturbations;
* :mod:`optim.problem` -- the pymoo ``ElementwiseProblem`` and the evaluation a worker runs;
* :mod:`optim.backends` -- serial, local processes, Dask distributed;
* :mod:`optim.store` -- the SQLite run store and its JSON checkpoints;
* :mod:`optim.algorithms` -- a stage: NSGA-II or CMA-ES with its cost, budget and seed;
* :mod:`optim.stopping` -- the stop rules as pymoo Terminations (the paper's stall rule among them);
* :mod:`optim.search` -- the loop: run, store, checkpoint and resume (by replay) any stage;
* :mod:`optim.walkers` -- the shipped walkers, the closest one to a body, scaling;
* :mod:`optim.scenario` -- a fit's scenario file (participant, start, stages);
* :mod:`optim.fit` -- ``python -m optim.fit --participant my.toml --out DIR``;
* :mod:`optim.config`, :mod:`optim.nsga` -- the paper's search alone, ``python -m optim.nsga --config run.toml``;
* :mod:`optim.results` -- the paper's optimum, front, archive and run facts;
* :mod:`optim.bound_check` -- diagnostics: bound parameters that bind, perturbations that fall;
* :mod:`optim.stiffness` -- re-optimisation of the tendon stiffnesses (Section IV-B, Table IV).
"""
