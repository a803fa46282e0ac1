"""The golden trajectory of the shipped walker: the nominal parameter set (``nominal_params()``)
on the nominal body, 2 s at the default step (0.5 ms), the state and the recorded outputs every
0.1 s, from the start state of :func:`neuromech.runner.initial_state`.

``tests/test_golden.py`` compares a fresh run against ``tests/data/golden_nominal.npz`` to
1e-12 (relative to each column's scale), so a restructuring of the step is shown to change
nothing.  Where a change alters the numbers on purpose, regenerate the file and say so in the
commit:

    .venv/bin/python tests/_golden.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "golden_nominal.npz"
DURATION, EVERY = 2.0, 0.1


def trajectory(x0: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """``t`` (s), ``X`` (state rows) and ``Y`` (output rows) every 0.1 s for 2 s, and ``x0``;
    ``x0`` defaults to the start state of :func:`neuromech.runner.initial_state`."""
    from neuromech.params import nominal_params
    from neuromech.runner import initial_state
    from neuromech.walker import SimConfig, load_walker

    cfg = SimConfig()
    p = nominal_params()
    x0 = initial_state(p, cfg) if x0 is None else np.asarray(x0, float)
    chunk = load_walker(cfg)["chunk"]
    n_chunks = round(DURATION / (cfg.record_dt * cfg.n_record))
    every = round(EVERY / cfg.record_dt)
    x, Xs, Ys = x0, [], []
    for _ in range(n_chunks):
        X, Y = (np.array(a).T for a in chunk(x, p))
        Xs.append(X)
        Ys.append(Y)
        x = X[-1]
    X, Y = np.vstack(Xs), np.vstack(Ys)
    k = np.arange(every - 1, X.shape[0], every)  # samples at 0.1, 0.2, ..., 2.0 s
    return {"t": (k + 1) * cfg.record_dt, "X": X[k], "Y": Y[k], "x0": x0}


def main() -> int:
    DATA.parent.mkdir(parents=True, exist_ok=True)
    g = trajectory()
    np.savez_compressed(DATA, **g)
    print(f"wrote {DATA}: {len(g['t'])} samples of {g['X'].shape[1]} states and {g['Y'].shape[1]} outputs")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    raise SystemExit(main())
