"""Standalone C export of the closed-loop walker, with a driver that simulates and writes CSV.

``python -m neuromech.export --out DIR`` writes (via :func:`eom.export.export_c`):

* ``walker.c``/``walker.h``: CasADi-generated ``walker_step(x, p) -> x_next`` (one step of
  ``dt`` s) and ``walker_outputs(x, p) -> y`` (recorded quantities);
* ``walker_doc.h``: calling convention, every state and output element with its unit, the
  parameter vector (names, units, nominal values ``WALKER_P_NOMINAL``);
* ``example_walker.c``: simulates ``argv[1]`` seconds (default 20) from the built-in initial
  state with the nominal parameters and writes ``walker.csv`` (time, coordinates and all
  outputs every ``substeps`` steps); build with ``gcc -O2 -o example example_walker.c
  walker.c -lm``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eom.export import ArgDoc, build_command, export_c, export_cli
from neuromech.params import ALL_PARAMS, nominal_params
from neuromech.walker import SimConfig, output_function, output_layout, state_layout, step_function


def _elements(layout) -> tuple[tuple[str, str], ...]:
    return tuple(zip(layout.element_names, layout.element_units))


def _c_array(name: str, values: np.ndarray) -> str:
    body = ",\n  ".join(", ".join(repr(float(v)) for v in values[i:i + 6]) for i in range(0, len(values), 6))
    return f"static const casadi_real {name}[{len(values)}] = {{\n  {body}\n}};"


def driver_source(basename: str, cfg: SimConfig, x0: np.ndarray) -> str:
    """C source of the example driver (simulate, write CSV)."""
    L, Y = state_layout(cfg), output_layout()
    cols = ["time [s]"] + [f"{n} [{u}]" for n, u in _elements(L)[:18]] + [f"{n} [{u}]" for n, u in _elements(Y)]
    B = basename.upper()
    return f"""/* example_{basename}.c: simulate the walker and write {basename}.csv.
 * Usage: ./example [seconds]   (default 20).  Step dt = {cfg.dt} s, a CSV row every
 * {cfg.substeps} steps: time, q and qd (18 values), then all outputs of walker_outputs.
 * Build: {' '.join(build_command(basename))}
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "{basename}_doc.h"

{_c_array("X0", x0)}

static int eval(int (*f)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int),
                const casadi_real* a0, const casadi_real* a1, casadi_real* r0,
                casadi_int* iw, casadi_real* w) {{
  const casadi_real* arg[4] = {{a0, a1, 0, 0}};
  casadi_real* res[2] = {{r0, 0}};
  return f(arg, res, iw, w, 0);
}}

int main(int argc, char** argv) {{
  double seconds = argc > 1 ? atof(argv[1]) : 20.0;
  long n_steps = (long)(seconds / {cfg.dt!r} + 0.5), k;
  casadi_int i, nx = {L.size}, ny = {Y.size};
  casadi_real *x = malloc(nx * sizeof(casadi_real)), *xn = malloc(nx * sizeof(casadi_real));
  casadi_real *y = malloc(ny * sizeof(casadi_real));
  casadi_int iw[64];
  casadi_real *w = malloc(((walker_step_SZ_W > walker_outputs_SZ_W ? walker_step_SZ_W : walker_outputs_SZ_W) + 1)
                          * sizeof(casadi_real));
  FILE* out = fopen("{basename}.csv", "w");
  if (!x || !xn || !y || !w || !out) return 1;
  fprintf(out, "{','.join(cols)}\\n");
  memcpy(x, X0, nx * sizeof(casadi_real));
  for (k = 0; k <= n_steps; ++k) {{
    if (k % {cfg.substeps} == 0) {{
      if (eval(walker_outputs, x, {B}_P_NOMINAL, y, iw, w)) return 2;
      fprintf(out, "%.17g", k * {cfg.dt!r});
      for (i = 0; i < 18; ++i) fprintf(out, ",%.17g", x[i]);
      for (i = 0; i < ny; ++i) fprintf(out, ",%.17g", y[i]);
      fprintf(out, "\\n");
    }}
    if (k == n_steps) break;
    if (eval(walker_step, x, {B}_P_NOMINAL, xn, iw, w)) return 3;
    memcpy(x, xn, nx * sizeof(casadi_real));
  }}
  fclose(out);
  printf("wrote {basename}.csv: %ld steps\\n", n_steps);
  return 0;
}}
"""


def export_walker(out_dir: Path, basename: str = "walker", cfg: SimConfig | None = None) -> list[Path]:
    """Export ``walker_step`` and ``walker_outputs`` with the simulating example driver."""
    from neuromech.runner import initial_state

    cfg = cfg or SimConfig()
    p = nominal_params()
    x0 = initial_state(p, cfg)
    fns = {"step": step_function(cfg), "outputs": output_function(cfg)}
    L, Y = state_layout(cfg), output_layout()
    docs = {"x": ArgDoc(f"simulation state ({L.size} values)", _elements(L)),
            "x_next": ArgDoc("state after one step", _elements(L)),
            "y": ArgDoc(f"recorded outputs ({Y.size} values)", _elements(Y))}
    description = (f"Closed-loop planar walker (Endo & Herr 2014 model, neuromech): body, muscles, clutch "
                   f"springs, contact, reflexes, state machines and exact delays in one step of dt = {cfg.dt} s "
                   f"(semi-implicit Euler; see neuromech/walker.py).\nFeedback delays: ankle {cfg.delay_ankle} s, "
                   f"hip {cfg.delay_hip} s, as ring buffers in the state.")
    return export_c(fns, out_dir, basename, description=description, arg_docs=docs,
                    param_table=[(s.name, s.unit, s.description, s.nominal) for s in ALL_PARAMS],
                    fn_docs={"step": "One closed-loop step.", "outputs": "Recorded quantities of a state."},
                    driver=driver_source(basename, cfg, x0))


def main(argv: list[str] | None = None) -> int:
    return export_cli(export_walker, "python -m neuromech.export", __doc__.splitlines()[0], "walker", argv)


if __name__ == "__main__":
    raise SystemExit(main())
