"""The compiled body: one call gives every body function, built once and cached.

>>> from eom.body import load_body
>>> body = load_body()              # compiled C (cached), or CasADi VM without a compiler
>>> qdd = body["forward_dynamics"](q, qd, tau, fext, p)

See :mod:`eom.functions` for the function signatures and :mod:`eom.compile` for the cache.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import casadi as ca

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
