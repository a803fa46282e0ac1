"""The compiled body: one call gives every body function, built once and cached.

:func:`numpy_body` takes and returns NumPy arrays (what a user calls)::

    import numpy as np
    from eom.body import numpy_body
    from eom.params import nominal_body_params

    body = numpy_body()                       # compiled C (cached), or CasADi VM without a compiler
    q, qd = np.zeros(9), np.zeros(9)          # pose (m, rad) and velocities: upright, hip at 0
    q[1] = 0.9                                # hip 0.9 m above the floor
    tau, fext = np.zeros(6), np.zeros(8)      # joint torques (N m), heel/ball forces (N)
    qdd = body["forward_dynamics"](q, qd, tau, fext, nominal_body_params())   # (9,) array
    e = body["energy"](q, qd, nominal_body_params())                          # e.kinetic, e.potential

:func:`load_body` gives the CasADi functions themselves (``casadi.DM`` results; ``.map(n)``
evaluates many poses at once).  See :mod:`eom.functions` for the function signatures and
:mod:`eom.compile` for the cache.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from eom.compile import Backend, load_or_build

_HERE = Path(__file__).parent
#: Files whose content defines the compiled body (any change triggers a rebuild).
BODY_SOURCES: tuple[Path, ...] = tuple(
    _HERE / f for f in ("derive.py", "params.py", "sym2casadi.py", "functions.py", "compile.py")
)


@lru_cache(maxsize=8)
def load_body(backend: Backend = "auto", verbose: bool = False) -> dict[str, ca.Function]:
    """All body functions (:data:`eom.functions.BODY_FUNCTION_NAMES`), compiled and cached.

    Memoised per process: the first call hashes the sources, asks the compiler for its version
    and loads the library; later calls return the same dict (do not modify it).  A source edit
    in a running process needs ``load_body.cache_clear()``."""
    from eom.functions import body_functions

    return load_or_build("body", body_functions, BODY_SOURCES, backend=backend, verbose=verbose)


def _as_numpy(fn: ca.Function) -> Callable:
    """``fn`` taking array-likes and returning NumPy: a column output as a 1-D array, a matrix
    as a 2-D array, a 1 x 1 output as a float; several outputs as a named tuple (CasADi's output
    names)."""
    names = fn.name_out()
    result = namedtuple(fn.name(), names) if len(names) > 1 else None

    def convert(v: ca.DM):
        a = np.array(v)
        if a.shape == (1, 1):
            return float(a[0, 0])
        return a.ravel() if a.shape[1] == 1 else a

    def call(*args):
        if len(args) != fn.n_in():
            raise TypeError(f"{fn.name()}({', '.join(fn.name_in())}): {len(args)} arguments given")
        out = fn(*(np.asarray(a, float).ravel() for a in args))
        out = out if isinstance(out, tuple) else (out,)
        return result(*map(convert, out)) if result else convert(out[0])

    call.__name__ = fn.name()
    call.__doc__ = (f"{fn.name()}({', '.join(fn.name_in())}) -> {', '.join(names)} as NumPy "
                    "(eom.functions has the layouts)")
    return call


@lru_cache(maxsize=8)
def numpy_body(backend: Backend = "auto") -> dict[str, Callable]:
    """:func:`load_body`'s functions taking and returning NumPy arrays (one pose per call):
    ``forward_dynamics(q, qd, tau, fext, p) -> qdd`` (9,), ``inverse_dynamics(q, qd, qdd, fext, p)
    -> (tau (6,), residual (3,))``, ``mass_forcing -> (M (9, 9), F (9,))``, ``contact_points``,
    ``body_com``, ``segment_kinematics`` and ``energy -> (kinetic, potential)`` floats; the
    outputs of a function with several are a named tuple (``e.kinetic``)."""
    return {name: _as_numpy(fn) for name, fn in load_body(backend).items()}
