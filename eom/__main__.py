"""``python -m eom``: build (or load from the cache) the compiled body and print a summary."""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--backend auto|c|vm``; exit 2 and one line for a bad argument."""
    from neuromech.cli import Parser, run

    ap = Parser(prog="python -m eom", description=__doc__)
    ap.add_argument("--backend", default="auto", choices=("auto", "c", "vm"), help="auto, c or vm")
    return run(ap.prog, lambda: _summary(ap.parse_args(argv)))


def _summary(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    from eom.body import load_body
    from eom.compile import cache_dir
    from eom.derive import COORDINATE_UNITS, COORDINATES
    from eom.params import BODY_PARAMS, as_dict, nominal_body_params, standing_hip_height, total_mass

    body = load_body(backend=args.backend, verbose=True)
    t_load = time.perf_counter() - t0
    print(f"body loaded in {t_load:.2f} s from {cache_dir()}")
    print("coordinates: " + ", ".join(f"{c} [{u}]" for c, u in zip(COORDINATES, COORDINATE_UNITS)))
    print("functions:")
    for f in body.values():
        ins = ", ".join(f"{f.name_in(i)}[{f.size1_in(i)}]" for i in range(f.n_in()))
        outs = ", ".join(f"{f.name_out(i)}[{f.size1_out(i)}x{f.size2_out(i)}]" for i in range(f.n_out()))
        print(f"  {f.name():20s} ({ins}) -> ({outs})  [{f.class_name()}]")
    p = nominal_body_params()
    print("nominal parameters:")
    for s in BODY_PARAMS:
        print(f"  {s.name:12s} {s.nominal:8.4g} {s.unit:7s} {s.description}")
    d = as_dict(p)
    q = np.zeros(9)
    q[1] = standing_hip_height(d)  # feet on the ground
    ke, pe = body["energy"](q, np.zeros(9), p)
    com, _ = body["body_com"](q, np.zeros(9), p)
    mass = total_mass(d)
    print(f"standing pose: hip height {q[1]:.3f} m, COM height {float(com[1]):.3f} m, "
          f"mass {mass:.2f} kg, potential energy {float(pe):.1f} J")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
