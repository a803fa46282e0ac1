"""OpenSim's inverse dynamics of an exported walk against the walker's own joint torques.

    python benchmarks/opensim_id_agreement.py [--participant WBDS01] [--duration 5] [--out DIR]

Simulates the participant's committed walker (as ``python -m neuromech.opensim_export
--participant WBDS01 --duration 5 --out DIR`` does), exports it twice, at the recorded 5-ms
rows and at every integrator step (``--every-step``), runs each exported
``walker_id_setup.xml`` through OpenSim's InverseDynamicsTool (in its own process,
:func:`neuromech.opensim_tools.inverse_dynamics`) and prints, per joint, the median, 90th
percentile and largest ``|ID - recorded torque|``, when the largest happened and the nearest
contact onset (heel strike or foot flat, the ball's touchdown), the largest more than 10 ms from
any contact onset, and the recorded peak torque.  Needs ``opensim`` (``pip install -e ".[validation]"``).

The differences are not an export error (tests/test_opensim_export.py: with the step's exact
accelerations OpenSim gives our inverse dynamics to 1e-9 N m): the tool differentiates the
coordinates with splines, which smooth the step-to-step acceleration jumps of contact onsets,
and the walker's step takes contact and joint-limit forces implicitly.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

IMPACT_WINDOW = 0.01   # s either side of a contact onset
BIG = 50.0             # N m


def agreement(res, out: Path, fine: bool) -> tuple[list[dict], dict]:
    """Per joint: median, 90th percentile and max of ``|ID - recorded|`` (N m), when the max
    happened, the nearest contact onset to it, the max away from contact onsets, the recorded
    peak; and the counts of joint-rows above :data:`BIG` N m, near an onset and in all."""
    from neuromech.metrics import gait_events
    from neuromech.opensim_export import JOINT_TAU, export_result, result_arrays
    from neuromech.opensim_tools import inverse_dynamics, read_sto

    paths = export_result(res, out, fine=fine)
    sto = read_sto(inverse_dynamics(paths["id_setup"]))
    a = result_arrays(res, fine)
    if not np.allclose(sto["time"], a["t"], atol=1e-6):
        raise RuntimeError("the inverse-dynamics rows are not the exported rows")
    ev = gait_events(res)
    onsets = sorted((float(x), f"{kind} {leg}") for leg in ("r", "l") for kind, times in
                    (("heel strike", ev[leg].heel_strike), ("foot flat", ev[leg].foot_flat)) for x in times
                    if np.isfinite(x))  # a stride without a flat foot has no foot-flat time (NaN)
    times = np.array([o[0] for o in onsets])
    t = a["t"]
    near_any = (np.min(np.abs(t[:, None] - times[None, :]), axis=1) <= IMPACT_WINDOW + 1e-9 if times.size
                else np.zeros(t.size, bool))
    rows, big_all, big_near = [], 0, 0
    for joint, col in JOINT_TAU:
        err = np.abs(sto[f"{joint}_moment"] - a["tau"][:, col])
        i = int(np.argmax(err))
        j = int(np.argmin(np.abs(times - t[i]))) if times.size else None
        big = err > BIG
        big_all += int(big.sum())
        big_near += int((big & near_any).sum())
        rows.append({"joint": joint, "median": float(np.median(err)), "p90": float(np.percentile(err, 90)),
                     "max": float(err[i]), "t_max": float(t[i]),
                     "onset": "none" if j is None else f"{onsets[j][1]} {1e3 * (t[i] - times[j]):+.1f} ms",
                     "max_away": float(err[~near_any].max()) if (~near_any).any() else float("nan"),
                     "peak_tau": float(np.abs(a["tau"][:, col]).max())})
    return rows, {"rows": int(t.size), "onsets": len(onsets), "big": big_all, "big_near": big_near,
                  "near_rows": int(near_any.sum())}


def table(rows: list[dict], info: dict, label: str) -> str:
    w = f"{1e3 * IMPACT_WINDOW:g} ms"
    lines = [f"{label}: {info['rows']} rows, {info['onsets']} contact onsets (heel strikes and foot flats), "
             f"{info['near_rows']} rows within {w} of one", "",
             f"| joint | median | 90th pct | max | at t | nearest contact onset | max beyond {w} of an onset | "
             "recorded peak torque |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['joint']} | {r['median']:.2f} | {r['p90']:.1f} | {r['max']:.0f} | {r['t_max']:.3f} s | "
                     f"{r['onset']} | {r['max_away']:.0f} | {r['peak_tau']:.0f} |")
    lines += ["", f"(N m.)  Joint-rows above {BIG:g} N m: {info['big']}, of which {info['big_near']} within {w} "
              "of a contact onset."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import neuromech as nm
    from neuromech.inputs import committed_walker
    from neuromech.opensim_tools import opensim_available

    ap = argparse.ArgumentParser(prog="python benchmarks/opensim_id_agreement.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--participant", default="WBDS01")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--out", default="out/opensim_id")
    args = ap.parse_args(argv)
    if not opensim_available():
        print("opensim is not installed (pip install -e \".[validation]\")", file=sys.stderr)
        return 2
    part = nm.load_participant(args.participant)
    res = nm.run(nm.load_params(committed_walker(args.participant), part), args.duration)
    print(f"participant {args.participant}, committed walker, {res.t_end:.2f} s ({res.status})\n")
    for fine, label in ((False, "5-ms rows (the default export)"), (True, "every integrator step (--every-step)")):
        rows, info = agreement(res, Path(args.out) / ("every_step" if fine else "rows_5ms"), fine)
        print(table(rows, info, label) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
