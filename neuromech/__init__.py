"""neuromech: the Endo & Herr (2014) walker, compiled, with its measures.

What a user calls first::

    import neuromech as nm

    part = nm.load_participant(1)                       # shipped number/name or a TOML file
    p = nm.load_params(nm.committed_walker(1), part)    # its committed walker (or your JSON file) on that body
    res = nm.run(p, 20.0)                               # a SimResult: status, cause, t_end, records
    res = nm.run(p, 20.0, perturbations=nm.Push(5.0, 0.1, 100.0))  # pushes, ground, slope: nm.Perturbations
    summary = nm.summarize(res)                         # speed, COT, R, energetics (JSON-ready)
    print(nm.summary_text(summary))                     # the short labelled reading simulate prints
    nm.write_outputs(res, "out/p01", part, plot=True)   # timeseries.csv, summary.json, run.png

``nm.run`` is :func:`neuromech.runner.simulate` (the package cannot also call it ``simulate``:
that is the command-line module, ``python -m neuromech.simulate``).

The modules, each importing only those below it:

* command line: :mod:`neuromech.simulate` (``main(argv) -> int``);
* files and plots of a run: :mod:`neuromech.writers` (CSV, JSON), :mod:`neuromech.plots`,
  :mod:`neuromech.figures` (the paper's figures);
* measures of a run: :mod:`neuromech.metrics` (summary, COT, R, energetics, gait events),
  built on :mod:`neuromech.measures` (the paper's measures) and :mod:`neuromech.gait` (events,
  strides, cycles, R), both pure NumPy;
* the run: :mod:`neuromech.runner` (``simulate``, ``SimResult``), :mod:`neuromech.outcome`
  (``Status`` and the checks), :mod:`neuromech.inputs` (participants, parameter files);
* the physics: :mod:`neuromech.walker` and its parts, :mod:`neuromech.params`.

The names are imported on first use, so ``import neuromech`` stays cheap.
"""

from __future__ import annotations

import importlib

#: public name -> (module, attribute)
_API = {
    "load_participant": ("neuromech.inputs", "load_participant"),
    "load_params": ("neuromech.inputs", "load_params"),
    "committed_walker": ("neuromech.inputs", "committed_walker"),
    "run": ("neuromech.runner", "simulate"),
    "SimResult": ("neuromech.runner", "SimResult"),
    "SimConfig": ("neuromech.walker", "SimConfig"),
    "Status": ("neuromech.outcome", "Status"),
    "Perturbations": ("neuromech.environment", "Perturbations"),
    "Push": ("neuromech.environment", "Push"),
    "Ground": ("neuromech.environment", "Ground"),
    "read_ground_csv": ("neuromech.environment", "read_ground_csv"),
    "summarize": ("neuromech.metrics", "summarize"),
    "write_outputs": ("neuromech.writers", "write_outputs"),
    "summary_text": ("neuromech.writers", "summary_text"),
    "plot_run": ("neuromech.plots", "plot_run"),
}

__all__ = list(_API)


def __getattr__(name: str):
    if name in _API:
        module, attr = _API[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'neuromech' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
