"""NSGA-II search over the walker's 28 optimisation parameters (Endo & Herr 2014, Section II-E).

* :mod:`optim.evaluate` -- ``evaluate(p, duration, cfg) -> Metrics``, pure;
* :mod:`optim.problem` -- the pymoo ``ElementwiseProblem`` (scaling, eq. 12/14 objectives,
  staged speed-band constraint);
* :mod:`optim.backends` -- serial, local processes, Dask distributed;
* :mod:`optim.store` -- the SQLite run store and checkpoints;
* :mod:`optim.config` -- run configuration TOML;
* :mod:`optim.nsga` -- the runner, ``python -m optim.nsga --config run.toml [--resume]``;
* :mod:`optim.results` -- the paper's optimum, front, archive and run facts;
* :mod:`optim.stiffness` -- re-optimisation of the tendon stiffnesses (Section IV-B, Table IV).
"""
