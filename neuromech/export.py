"""Standalone C export of the closed-loop walker for a body and its parameters, with a driver
that simulates, stops at a fall and writes CSV.

    python -m neuromech.export --out DIR                                  # participant 1, its walker
    python -m neuromech.export --participant WBDS01 --out DIR             # WBDS01's committed walker
    python -m neuromech.export --participant me.toml --params my.json --out DIR --basename me

writes (via eom.export.export_c), for a basename B (default walker):

* B.c, B.h: CasADi-generated B_step(x, p) -> x_next (one step of dt s) and
  B_outputs(x, p) -> y (recorded quantities); every exported C function starts with B_;
* B_doc.h: calling convention, every state and output element with its unit, the parameter
  vector (names, units, nominal values B_P_NOMINAL);
* example_B.c: simulates argv[1] seconds (default 20) from the initial state of these
  parameters and writes B.csv (time, coordinates and all outputs every substeps steps, the
  rows neuromech.runner.simulate records); it stops at the step where the walker falls or
  its state becomes non-finite, writes that step as the last row and says so on stdout;
  build: gcc -O2 -o example example_B.c B.c -lm; a shared library:
  gcc -O2 -shared -fPIC -o libB.so B.c -lm.

The parameters (--participant, --params: as for neuromech.simulate; a shipped participant
defaults to its committed walker) are written into the driver as B_P_RUN.  The driver's fall
criteria are those of neuromech.outcome, checked after every step: hip height below
FALL_HIP_FRACTION (0.6) of the standing hip height of this body, or |HAT pitch| beyond
FALL_PITCH (60 deg); a non-finite state is a blow-up.  The runner's other blow-up checks
(physical ranges of fibre lengths, activations, forces ...) are not in the driver.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from eom.export import ArgDoc, build_command, export_c, shared_library_command
from neuromech.outcome import FALL_HIP_FRACTION, FALL_PITCH
from neuromech.params import ALL_PARAMS, PARAM_NAMES, nominal_params
from neuromech.walker import SimConfig, output_function, output_layout, state_layout, step_function

__all__ = ["driver_source", "export_walker", "fall_thresholds", "main"]


def _elements(layout) -> tuple[tuple[str, str], ...]:
    return tuple(zip(layout.element_names, layout.element_units))


def _c_array(name: str, values: np.ndarray) -> str:
    body = ",\n  ".join(", ".join(repr(float(v)) for v in values[i:i + 6]) for i in range(0, len(values), 6))
    return f"static const casadi_real {name}[{len(values)}] = {{\n  {body}\n}};"


def fall_thresholds(p: np.ndarray) -> tuple[float, float]:
    """``(hip height below which the walker fell, m; |pitch| beyond which it fell, rad)`` for
    parameters ``p``: the criteria of :class:`neuromech.outcome.SampleChecker`."""
    from eom.params import standing_hip_height

    P = dict(zip(PARAM_NAMES, np.asarray(p, float).tolist()))
    return FALL_HIP_FRACTION * float(standing_hip_height(P)), FALL_PITCH


def driver_source(basename: str, cfg: SimConfig, x0: np.ndarray, p: np.ndarray, source: str = "") -> str:
    """C source of the example driver: simulate from ``x0`` with parameters ``p``, write
    ``<basename>.csv``, stop at a fall or blow-up (see the module docstring).  ``source``
    says where ``p`` came from (a comment in the driver)."""
    L, Y = state_layout(cfg), output_layout()
    cols = ["time [s]"] + [f"{n} [{u}]" for n, u in _elements(L)[:18]] + [f"{n} [{u}]" for n, u in _elements(Y)]
    B = basename.upper()
    step, outs = f"{basename}_step", f"{basename}_outputs"
    hip_min, pitch_max = fall_thresholds(p)
    q0 = L["q"].start
    return f"""/* example_{basename}.c: simulate the walker and write {basename}.csv.
 * Usage: ./example [seconds]   (default 20).  Step dt = {cfg.dt} s, a CSV row every
 * {cfg.substeps} steps: time, q and qd (18 values), then all outputs of {outs}.
 * Parameters: {basename.upper()}_P_RUN below ({source or "as exported"}).
 * Stops at the first step where the walker falls (hip y < {hip_min!r} m, i.e. {FALL_HIP_FRACTION:g} x
 * the standing hip height, or |pitch| > {pitch_max!r} rad) or its state is not finite; that
 * step is the last CSV row, and the outcome is printed on stdout.
 * Build: {' '.join(build_command(basename))}
 * Shared library: {' '.join(shared_library_command(basename))}
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "{basename}_doc.h"

{_c_array("X0", x0)}

/* the parameters of this export, ordered as {B}_P_NOMINAL */
{_c_array(f"{B}_P_RUN", p)}

#define HIP_Y {q0 + 1}
#define PITCH {q0 + 2}
#define HIP_MIN {hip_min!r}
#define PITCH_MAX {pitch_max!r}

static int eval(int (*f)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int),
                const casadi_real* a0, const casadi_real* a1, casadi_real* r0,
                casadi_int* iw, casadi_real* w) {{
  const casadi_real* arg[4] = {{a0, a1, 0, 0}};
  casadi_real* res[2] = {{r0, 0}};
  return f(arg, res, iw, w, 0);
}}

static void row(FILE* out, double t, const casadi_real* x, const casadi_real* y, casadi_int ny) {{
  casadi_int i;
  fprintf(out, "%.17g", t);
  for (i = 0; i < 18; ++i) fprintf(out, ",%.17g", x[i]);
  for (i = 0; i < ny; ++i) fprintf(out, ",%.17g", y[i]);
  fprintf(out, "\\n");
}}

/* 0: walking; 1: fell; 2: blew up (the reason in why) */
static int outcome(const casadi_real* x, casadi_int nx, char* why, size_t n) {{
  casadi_int i;
  for (i = 0; i < nx; ++i)
    if (!isfinite(x[i])) {{
      snprintf(why, n, "blew up (non-finite state x[%lld])", (long long)i);
      return 2;
    }}
  if (x[HIP_Y] < HIP_MIN) {{
    snprintf(why, n, "fell (hip too low, %.6g m < %.6g m)", x[HIP_Y], HIP_MIN);
    return 1;
  }}
  if (fabs(x[PITCH]) > PITCH_MAX) {{
    snprintf(why, n, "fell (HAT pitch beyond 60 deg, %.1f deg)", x[PITCH] * 180.0 / 3.14159265358979323846);
    return 1;
  }}
  return 0;
}}

int main(int argc, char** argv) {{
  double seconds = argc > 1 ? atof(argv[1]) : 20.0;
  long n_steps = (long)(seconds / {cfg.dt!r} + 0.5), k;
  casadi_int nx = {L.size}, ny = {Y.size};
  casadi_real *x = malloc(nx * sizeof(casadi_real)), *xn = malloc(nx * sizeof(casadi_real));
  casadi_real *y = malloc(ny * sizeof(casadi_real));
  casadi_int iw[64];
  casadi_real *w = malloc(((({step}_SZ_W > {outs}_SZ_W) ? {step}_SZ_W : {outs}_SZ_W) + 1)
                          * sizeof(casadi_real));
  char why[128] = "";
  int state = 0;
  FILE* out = fopen("{basename}.csv", "w");
  if (!x || !xn || !y || !w || !out) return 1;
  fprintf(out, "{','.join(cols)}\\n");
  memcpy(x, X0, nx * sizeof(casadi_real));
  for (k = 0; k <= n_steps; ++k) {{
    if (k % {cfg.substeps} == 0 || state) {{
      if (eval({outs}, x, {B}_P_RUN, y, iw, w)) return 2;
      row(out, k * {cfg.dt!r}, x, y, ny);
    }}
    if (state || k == n_steps) break;
    if (eval({step}, x, {B}_P_RUN, xn, iw, w)) return 3;
    memcpy(x, xn, nx * sizeof(casadi_real));
    state = outcome(x, nx, why, sizeof why);
  }}
  fclose(out);
  if (state)
    printf("wrote {basename}.csv: the walker %s at t = %.4f s (step %ld of %ld)\\n", why, k * {cfg.dt!r},
           k, n_steps);
  else
    printf("wrote {basename}.csv: walked %ld steps (%g s)\\n", n_steps, n_steps * {cfg.dt!r});
  return 0;
}}
"""


def export_walker(out_dir: Path, basename: str = "walker", cfg: SimConfig | None = None,
                  p: np.ndarray | None = None, source: str = "") -> list[Path]:
    """Export ``<basename>_step`` and ``<basename>_outputs`` with the simulating example driver
    for parameters ``p`` (default: the nominal values), started from
    :func:`neuromech.runner.initial_state`; ``source`` names where ``p`` came from.  Returns the
    paths written; a ``p`` without a feasible start raises ValueError."""
    from neuromech.params import validate
    from neuromech.runner import start_state

    cfg = cfg or SimConfig()
    p = nominal_params() if p is None else validate(p)
    x0, why = start_state(p, cfg)
    if why is not None:
        raise ValueError(f"no feasible start for these parameters: {why}")
    fns = {"step": step_function(cfg), "outputs": output_function(cfg)}
    L, Y = state_layout(cfg), output_layout()
    docs = {"x": ArgDoc(f"simulation state ({L.size} values)", _elements(L)),
            "x_next": ArgDoc("state after one step", _elements(L)),
            "y": ArgDoc(f"recorded outputs ({Y.size} values)", _elements(Y))}
    description = (f"Closed-loop planar walker (Endo & Herr 2014 model, neuromech): body, muscles, clutch "
                   f"springs, contact, reflexes, state machines and exact delays in one step of dt = {cfg.dt} s "
                   f"(semi-implicit Euler; see neuromech/walker.py).\nFeedback delays: ankle {cfg.delay_ankle} s, "
                   f"hip {cfg.delay_hip} s, as ring buffers in the state.\nThe example driver runs the "
                   f"parameters {source or 'given to the export'} ({basename.upper()}_P_RUN in "
                   f"example_{basename}.c).")
    return export_c(fns, out_dir, basename, description=description, arg_docs=docs,
                    param_table=[(s.name, s.unit, s.description, s.nominal) for s in ALL_PARAMS],
                    fn_docs={"step": "One closed-loop step.", "outputs": "Recorded quantities of a state."},
                    driver=driver_source(basename, cfg, x0, p, source),
                    readme_driver=(f"example driver: simulates ./example [seconds] (default 20) and writes "
                                   f"{basename}.csv; stops at a fall and says so"),
                    command="python -m neuromech.export")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring); returns the exit status (2: usage error)."""
    from neuromech.cli import Parser, UsageError, name_stem, output_folder, run
    from neuromech.inputs import PARAMS_HELP, PARTICIPANT_HELP, HelpFormatter, load_body, load_params, params_file

    prog = "python -m neuromech.export"
    ap = Parser(prog=prog, description=__doc__, formatter_class=HelpFormatter)
    ap.add_argument("--out", required=True, help="output folder (created if needed)")
    ap.add_argument("--basename", default="walker",
                    help="C file basename and prefix of every exported C function (<basename>_step ...), "
                         "a C identifier")
    ap.add_argument("--participant", default="1", help=PARTICIPANT_HELP)
    ap.add_argument("--params", default=None, help=PARAMS_HELP)

    def body() -> int:
        a = ap.parse_args(argv)
        basename = name_stem("--basename", a.basename, identifier=True)
        try:
            part = load_body(a.participant)
        except ValueError as e:
            raise UsageError(f"--participant: {e}") from None
        path = params_file(a.participant, a.params)
        try:
            p = load_params(path, part)
        except ValueError as e:
            raise UsageError(f"--params: {e}") from None
        out = output_folder("--out", a.out)
        who = "the nominal body" if part is None else f"participant {part.name}"
        source = f"{who}, {'nominal values' if path is None else path}"
        try:
            written = export_walker(out, basename, p=p, source=source)
        except ValueError as e:
            raise UsageError(f"--params: {e}") from None
        for path_ in written:
            print(path_)
        return 0

    return run(prog, body)


if __name__ == "__main__":
    raise SystemExit(main())
