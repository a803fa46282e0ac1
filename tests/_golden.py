"""The golden trajectory of the shipped walker: the nominal parameter set (``nominal_params()``)
on the nominal body, 2 s at the default step (0.5 ms), the state and the recorded outputs every
0.1 s, from the start state of :func:`neuromech.runner.initial_state`.

``tests/test_golden.py`` compares a fresh run against ``tests/data/golden_nominal.npz`` to
1e-12 (relative to each column's scale), so a restructuring of the step is shown to change
nothing.  Where a change alters the numbers on purpose, regenerate the file and say so in the
commit:

    .venv/bin/python tests/_golden.py

The file also holds the state and output names (``x_names``, ``y_names``).  Where a change only
adds state or output columns, regenerate and show that every column of the previous file is bit
for bit the same (the columns matched by name; a file without names is read with today's
names less the ``--new`` ones):

    .venv/bin/python tests/_golden.py --compare OLD.npz [--new W_push,...]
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


def names() -> dict[str, np.ndarray]:
    """Today's state and output names (``x_names``, ``y_names``)."""
    from neuromech.walker import SimConfig, output_layout, state_layout

    return {"x_names": np.array(state_layout(SimConfig()).element_names),
            "y_names": np.array(output_layout().element_names)}


def compare(old: Path, new: Path = DATA, added: tuple[str, ...] = ()) -> int:
    """Print whether every column of the golden file ``old`` is bit for bit the same in ``new``
    (matched by name; ``added``: names ``new`` has and ``old``, a file without names, had not).
    Returns 0 when all are, 1 otherwise."""
    with np.load(old) as o, np.load(new) as n:
        o, n = {k: o[k] for k in o.files}, {k: n[k] for k in n.files}
    cur = names()
    bad = 0
    ok = np.array_equal(o["t"], n["t"])
    print(f"t: {'bit-identical' if ok else 'DIFFERS'}")
    bad += not ok
    for key, which in (("x_names", "X"), ("x_names", "x0"), ("y_names", "Y")):
        new_names = list(n.get(key, cur[key]))
        old_names = list(o[key]) if key in o else [c for c in new_names if c not in added]
        if len(old_names) != (o[which].shape[-1]):
            print(f"{which}: the old file has {o[which].shape[-1]} columns, {len(old_names)} names")
            return 1
        old_names, new_names = [str(c) for c in old_names], [str(c) for c in new_names]
        differ = [c for i, c in enumerate(old_names)
                  if c not in new_names or not np.array_equal(o[which][..., i], n[which][..., new_names.index(c)])]
        extra = [c for c in new_names if c not in old_names]
        print(f"{which}: {len(old_names)} previous columns, {len(old_names) - len(differ)} bit-identical"
              + (f", DIFFERING: {differ}" if differ else "") + (f"; new columns: {extra}" if extra else ""))
        bad += bool(differ)
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Write (or compare) the golden trajectory of tests/test_golden.py.")
    ap.add_argument("--compare", metavar="OLD.npz", help="compare the committed file with this previous one")
    ap.add_argument("--new", default="", help="comma-separated columns added since OLD.npz (without names)")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(Path(args.compare), DATA, tuple(s for s in args.new.split(",") if s))
    DATA.parent.mkdir(parents=True, exist_ok=True)
    g = trajectory()
    np.savez_compressed(DATA, **g, **names())
    print(f"wrote {DATA}: {len(g['t'])} samples of {g['X'].shape[1]} states and {g['Y'].shape[1]} outputs")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    raise SystemExit(main())
