"""Standalone C export of CasADi functions, with a documentation header, for other tools.

:func:`export_c` is generic (any dict of CasADi functions); :func:`export_body` applies it
to the body functions of :mod:`eom.functions`.  For a basename ``body`` the output folder
holds

* ``body.c``, ``body.h``: CasADi-generated code (:func:`eom.compile.generate_c`);
* ``body_doc.h``: a comment block documenting the calling convention and, per function,
  its C entry points, every input/output (shape, storage layout, element names and units)
  and the parameter vector; plus ``#define BODY_P_<NAME> index`` macros, the nominal
  values ``static const casadi_real BODY_P_NOMINAL[BODY_N_P]`` and element index macros
  such as ``BODY_Q_PITCH``.  It includes ``body.h``, so it is the one header to include;
* ``example_body.c``: a driver evaluating ``body_forward_dynamics`` at :data:`EXAMPLE_INPUTS`
  with the nominal parameters and printing ``qdd`` one number per line (``%.17g``);
* ``Makefile`` and ``README.txt`` with the build line
  ``gcc -O2 -o example example_body.c body.c -lm`` -- only a C compiler and libm needed --
  and the shared-library build ``gcc -O2 -shared -fPIC -o libbody.so body.c -lm``
  (:func:`shared_library_command`; ``make lib``), for ``dlopen``/``ctypes``.

Every exported C function is ``<basename>_<function>`` (``body_forward_dynamics``,
``body_energy``, ...; for the walker ``walker_step``, ``walker_outputs``), with CasADi's
companions (``<basename>_<function>_work``, ``_incref``, ...), so two exports with different
basenames link into one program; CasADi's helpers are ``static``.

Command line: ``python -m eom.export --out DIR [--basename body]`` or ``neuromech-export-body``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from eom.compile import generate_c

__all__ = ["ArgDoc", "EXAMPLE_INPUTS", "body_arg_docs", "build_command", "driver_source",
           "export_body", "export_c", "export_cli", "main", "shared_library_command", "symbol_names"]

ParamRow = tuple[str, str, str, float]  # name, unit, description, nominal
_IDENT = re.compile(r"[A-Za-z_]\w*\Z")


@dataclass(frozen=True)
class ArgDoc:
    """Documentation of one function input or output.

    ``elements``: ``(name, unit)`` of each stored entry in memory order (empty: described
    by ``description`` only, e.g. for a matrix).
    """

    description: str
    elements: tuple[tuple[str, str], ...] = ()


def build_command(basename: str, cc: str = "gcc") -> list[str]:
    """The one-line build of the example driver (run inside the export folder)."""
    return [cc, "-O2", "-o", "example", f"example_{basename}.c", f"{basename}.c", "-lm"]


def shared_library_command(basename: str, cc: str = "gcc") -> list[str]:
    """The one-line build of ``lib<basename>.so`` from the exported C (run inside the export
    folder): position-independent code, every ``<basename>_*`` function exported."""
    return [cc, "-O2", "-shared", "-fPIC", "-o", f"lib{basename}.so", f"{basename}.c", "-lm"]


def symbol_names(fns: Mapping[str, ca.Function], basename: str) -> dict[str, str]:
    """The C name of each function of ``fns`` (keyed as ``fns``): ``<basename>_<key>``."""
    return {key: f"{basename}_{key}" for key in fns}


def _rename_symbols(paths: Sequence[Path], renames: Mapping[str, str]) -> None:
    """Rename the generated functions (and their ``_work``, ``_incref`` ... companions) in the
    files ``paths``: every identifier that is, or starts with ``<old>_``, an old name."""
    todo = {old: new for old, new in renames.items() if old != new}
    if not todo:
        return
    pattern = re.compile(r"\b(" + "|".join(sorted(map(re.escape, todo), key=len, reverse=True)) + r")(?=\b|_)")
    for path in paths:
        path.write_text(pattern.sub(lambda m: todo[m.group(1)], path.read_text()))


def _c_text(text: str) -> str:
    return text.replace("*/", "* /")


def _macro(*parts: str) -> str:
    return "_".join(re.sub(r"\W", "_", p).upper() for p in parts)


def _c_double(v: float) -> str:
    if not math.isfinite(v):
        raise ValueError(f"cannot write the non-finite value {v!r} as a C constant")
    return repr(float(v))


def _sz(header: str, name: str, f: ca.Function) -> dict[str, int]:
    """Work sizes as the generated code reports them (``<name>_SZ_*`` in the header)."""
    found = dict(re.findall(rf"#define {re.escape(name)}_SZ_(ARG|RES|IW|W) (\d+)", header))
    fallback = {"ARG": f.sz_arg(), "RES": f.sz_res(), "IW": f.sz_iw(), "W": f.sz_w()}
    return {k: int(found.get(k, fallback[k])) for k in fallback}


def _io_doc(f: ca.Function, kind: str, i: int, arg_docs: Mapping[str, ArgDoc],
            elements: dict[str, tuple[str, tuple[tuple[str, str], ...]]], cname: str = "") -> list[str]:
    """Comment lines documenting input (``kind='arg'``) or output (``kind='res'``) number i.

    Element lists are written once: ``elements`` records, per ``arg_docs`` key, where they
    were first written and the elements themselves; ``cname`` is the function's C name."""
    name = f.name_in(i) if kind == "arg" else f.name_out(i)
    sp = f.sparsity_in(i) if kind == "arg" else f.sparsity_out(i)
    key = f"{f.name()}.{name}" if f"{f.name()}.{name}" in arg_docs else name
    doc = arg_docs.get(key, ArgDoc("(undocumented)"))
    nr, nc, nnz = sp.size1(), sp.size2(), sp.nnz()
    if not sp.is_dense():
        layout = (f"sparse, {nnz} nonzeros in compressed-column order, pattern from "
                  f"{cname or f.name()}_sparsity_{'in' if kind == 'arg' else 'out'}({i})")
    elif nc == 1 or nr == 1:
        layout = f"dense vector, element k at {name}[k]"
    else:
        layout = f"dense, column-major: {name}(i,j) at {name}[i + {nr}*j]"
    lines = [f"{kind}[{i}] {name}: {nr}x{nc}, {nnz} values, {layout}",
             f"    {doc.description}"]
    if doc.elements:
        if len(doc.elements) != nnz:
            raise ValueError(f"{f.name()}.{name}: {len(doc.elements)} element docs for {nnz} values")
        if key in elements:
            lines.append(f"    elements as in {elements[key][0]} above")
        else:
            lines += [f"    {name}[{k}] = {el} ({unit})" for k, (el, unit) in enumerate(doc.elements)]
            elements[key] = (f"{cname or f.name()} {kind}[{i}]", doc.elements)
    return lines


def export_c(
    fns: Mapping[str, ca.Function],
    out_dir: Path,
    basename: str,
    *,
    description: str,
    arg_docs: Mapping[str, ArgDoc],
    param_table: Sequence[ParamRow],
    fn_docs: Mapping[str, str] | None = None,
    param_arg: str = "p",
    driver: str | None = None,
    readme_driver: str = "example driver, prints one number per line",
    command: str = "python -m eom.export",
) -> list[Path]:
    """Write standalone C code and its documentation for ``fns`` into ``out_dir``.

    ``arg_docs`` is keyed by input/output name (``"q"``) or, to override it for one
    function, ``"<function>.<name>"``; the parameter input ``param_arg`` is documented from
    ``param_table`` unless given.  ``fn_docs`` holds a one-paragraph description per
    function name (the key of ``fns``).  Each function's C name is ``<basename>_<key>``
    (:func:`symbol_names`).  ``driver`` is the C source of ``example_<basename>.c`` (see
    :func:`driver_source`); with it a ``Makefile`` and ``README.txt`` are written too,
    ``readme_driver`` the README's line on what the driver does.  Returns the paths written.
    """
    if not _IDENT.match(basename):
        raise ValueError(f"basename must be a C identifier, got {basename!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    symbols = symbol_names(fns, basename)
    c_file = generate_c(dict(fns), out_dir, basename)
    h_file = out_dir / f"{basename}.h"
    _rename_symbols([c_file, h_file], {f.name(): symbols[k] for k, f in fns.items()})
    header = h_file.read_text()
    B = _macro(basename)
    docs = dict(arg_docs)
    if param_table and param_arg not in docs:
        docs[param_arg] = ArgDoc(f"parameter vector ({B}_N_P entries): names, units and index macros "
                                 f"{B}_P_<NAME> in PARAMETER VECTOR below; nominal values "
                                 f"{B}_P_NOMINAL")
        for f in fns.values():
            if param_arg in f.name_in() and f.nnz_in(param_arg) != len(param_table):
                raise ValueError(f"{f.name()}.{param_arg} has {f.nnz_in(param_arg)} values, "
                                 f"param_table {len(param_table)} rows")

    elements: dict[str, tuple[str, tuple[tuple[str, str], ...]]] = {}
    body = [f"{basename}: C code generated by CasADi {ca.__version__} from neuromech ({command}).",
            "", *description.strip().splitlines(), "",
            "CALLING CONVENTION (the same for every function f below)",
            "  int f(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);",
            "    arg: array of at least f_SZ_ARG input pointers (a NULL input reads as zeros),",
            "    res: array of at least f_SZ_RES output pointers (NULL: output not computed),",
            "    iw:  f_SZ_IW casadi_int of scratch, w: f_SZ_W casadi_real of scratch,",
            "    mem: value from f_checkout(); returns 0 on success.",
            "  int f_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);",
            "    the array sizes above at run time (f_work_bytes: the same in bytes).",
            "  void f_incref(void), f_decref(void): call before first / after last use;",
            "  int f_checkout(void), void f_release(int mem): get / give back a memory slot.",
            "  casadi_int f_n_in(void), f_n_out(void); const char* f_name_in(i), f_name_out(i);",
            "  const casadi_int* f_sparsity_in(i), f_sparsity_out(i):",
            "    {nrow, ncol, colind[ncol+1], row[nnz]} (compressed column storage).",
            f"  casadi_real is double and casadi_int long long int unless defined before including "
            f"{basename}.h;",
            f"  if you change them, define them identically when compiling {basename}.c.",
            "  Matrices are stored column-major; all values are in SI units.", "",
            f"BUILD: {' '.join(build_command(basename))}   (only a C compiler and libm needed)",
            f"SHARED LIBRARY: {' '.join(shared_library_command(basename))}", ""]
    for name, f in fns.items():
        fname = symbols[name]
        sz = _sz(header, fname, f)
        sig = ", ".join(f"{f.name_in(i)}[{f.nnz_in(i)}]" for i in range(f.n_in()))
        out = ", ".join(f"{f.name_out(i)}[{f.nnz_out(i)}]" for i in range(f.n_out()))
        body += [f"FUNCTION {fname}: ({sig}) -> ({out})"]
        if fn_docs and name in fn_docs:
            body += [f"  {line}" for line in fn_docs[name].strip().splitlines()]
        body += [f"  int {fname}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
                 "casadi_real* w, int mem);",
                 f"  {fname}_work(): sz_arg = {sz['ARG']}, sz_res = {sz['RES']}, sz_iw = {sz['IW']}, "
                 f"sz_w = {sz['W']} (macros {fname}_SZ_ARG ... {fname}_SZ_W);",
                 f"  also {fname}_incref/_decref/_checkout/_release/_n_in/_n_out/_name_in/_name_out/"
                 "_sparsity_in/_sparsity_out/_work_bytes."]
        for kind, n in (("arg", f.n_in()), ("res", f.n_out())):
            for i in range(n):
                lines = _io_doc(f, kind, i, docs, elements, fname)
                body += [f"  {line}" for line in lines]
        body.append("")
    if param_table:
        body += [f"PARAMETER VECTOR {param_arg} ({len(param_table)} entries): "
                 f"index macro, name, unit, nominal value, description"]
        w = max(len(r[0]) for r in param_table)
        body += [f"  [{i:2d}] {B}_P_{_macro(n):<{w}}  {n:<{w}}  {u:<7} {_c_double(v):>8}  {d}"
                 for i, (n, u, d, v) in enumerate(param_table)]

    defs: dict[str, str] = {}

    def define(name: str, value: str) -> None:
        if defs.setdefault(name, value) != value:
            raise ValueError(f"conflicting C macro {name}: {defs[name]} vs {value}")

    if param_table:
        define(f"{B}_N_P", str(len(param_table)))
        for i, row in enumerate(param_table):
            define(f"{B}_P_{_macro(row[0])}", str(i))
    for key, (_, els) in elements.items():
        if key != param_arg and len(els) > 1:
            for k, (el, _) in enumerate(els):
                define(_macro(B, key, el), str(k))
    guard = f"{B}_DOC_H"
    text = ["/*", *(_c_text(f" * {line}".rstrip()) for line in body), " */",
            f"#ifndef {guard}", f"#define {guard}", "", f'#include "{basename}.h"', "",
            *(f"#define {k} {v}" for k, v in defs.items()), ""]
    if param_table:
        vals = ", ".join(_c_double(r[3]) for r in param_table)
        text += ["/* nominal parameter values, ordered as the parameter vector */",
                 f"static const casadi_real {B}_P_NOMINAL[{B}_N_P] = {{{vals}}};", ""]
    text += [f"#endif /* {guard} */", ""]
    doc_file = out_dir / f"{basename}_doc.h"
    doc_file.write_text("\n".join(text))
    written = [c_file, h_file, doc_file]

    if driver is not None:
        ex = out_dir / f"example_{basename}.c"
        ex.write_text(driver)
        cmd = " ".join(build_command(basename))
        mk = out_dir / "Makefile"
        lib = " ".join(shared_library_command(basename, "$(CC)"))
        mk.write_text(f"CC ?= gcc\n\nexample: example_{basename}.c {basename}.c {basename}.h "
                      f"{basename}_doc.h\n\t{' '.join(build_command(basename, '$(CC)'))}\n\n"
                      f"lib: lib{basename}.so\n\nlib{basename}.so: {basename}.c {basename}.h\n\t{lib}\n\n"
                      f"clean:\n\trm -f example lib{basename}.so\n\n.PHONY: clean lib\n")
        readme = out_dir / "README.txt"
        readme.write_text(
            f"{basename}: standalone C code generated by neuromech ({command}), CasADi "
            f"{ca.__version__}.\n\n{basename}.c, {basename}.h  generated functions "
            f"({', '.join(symbols.values())})\n{basename}_doc.h  documentation, "
            f"parameter macros and nominal values (include this)\nexample_{basename}.c  "
            f"{readme_driver}\n\nBuild and run (needs only a C compiler and "
            f"libm):\n\n    {cmd}\n    ./example\n\nor: make\n\n"
            f"As a shared library (for dlopen, Python's ctypes, MATLAB's loadlibrary ...):\n\n"
            f"    {' '.join(shared_library_command(basename))}\n\nor: make lib.  Every function "
            f"is called as documented in {basename}_doc.h (CALLING CONVENTION).\n")
        written += [ex, mk, readme]
    return written


def driver_source(fn: ca.Function, basename: str, inputs: Mapping[str, Sequence[float] | str],
                  comment: str = "", symbol: str | None = None) -> str:
    """C source of a driver evaluating ``fn`` (from ``<basename>.c``) once and printing all
    its outputs, value by value in order, one per line with ``%.17g``.

    ``inputs`` maps input names to values (length nnz) or to a C expression of type
    ``const casadi_real*`` (e.g. ``"BODY_P_NOMINAL"``); missing inputs are zero (NULL).
    ``symbol``: the function's C name (default ``<basename>_<fn.name()>``, as :func:`export_c`
    names it).
    """
    name = symbol or f"{basename}_{fn.name()}"
    unknown = set(inputs) - set(fn.name_in())
    if unknown:
        raise ValueError(f"{fn.name()} has no input(s) {sorted(unknown)}")
    decl, setarg = [], []
    for i in range(fn.n_in()):
        v = inputs.get(fn.name_in(i))
        if isinstance(v, str):
            setarg.append(f"  arg[{i}] = {v};")
        elif v is not None:
            if len(v) != fn.nnz_in(i):
                raise ValueError(f"{fn.name()}.{fn.name_in(i)} needs {fn.nnz_in(i)} values, got {len(v)}")
            decl.append(f"  static const casadi_real in{i}[{len(v)}] = "
                        f"{{{', '.join(_c_double(x) for x in v)}}};")
            setarg.append(f"  arg[{i}] = in{i};")
    outs = [f"  static casadi_real out{i}[{max(fn.nnz_out(i), 1)}];" for i in range(fn.n_out())]
    prints = [f"  for (k = 0; k < {fn.nnz_out(i)}; ++k) printf(\"%.17g\\n\", out{i}[k]);"
              for i in range(fn.n_out())]
    cmt = "\n".join(_c_text(f" * {line}".rstrip()) for line in comment.strip().splitlines())
    return f"""/* example_{basename}.c: evaluate {name} once and print its outputs
 * ({', '.join(fn.name_out())}), one value per line (%.17g).
{cmt}
 * Build: {' '.join(build_command(basename))}
 */
#include <stdio.h>
#include <stdlib.h>
#include "{basename}_doc.h"

int main(void) {{
{chr(10).join(decl)}
{chr(10).join(outs)}
  casadi_int sz_arg, sz_res, sz_iw, sz_w, k;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  int mem, flag;
  if ({name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  arg = (const casadi_real**)calloc(sz_arg + 1, sizeof(*arg));
  res = (casadi_real**)calloc(sz_res + 1, sizeof(*res));
  iw = (casadi_int*)malloc((sz_iw + 1) * sizeof(*iw));
  w = (casadi_real*)malloc((sz_w + 1) * sizeof(*w));
  if (!arg || !res || !iw || !w) return 1;
{chr(10).join(setarg)}
{chr(10).join(f"  res[{i}] = out{i};" for i in range(fn.n_out()))}
  {name}_incref();
  mem = {name}_checkout();
  flag = {name}(arg, res, iw, w, mem);
  {name}_release(mem);
  {name}_decref();
  if (flag) {{
    fprintf(stderr, "{name} failed (%d)\\n", flag);
    return 1;
  }}
{chr(10).join(prints)}
  free(arg);
  free(res);
  free(iw);
  free(w);
  return 0;
}}
"""


# --------------------------------------------------------------------------------- the body

#: State of the example driver (mid-stance on the right foot, all values in SI units).
EXAMPLE_INPUTS: dict[str, tuple[float, ...]] = {
    "q": (0.3, 0.92, 0.05, 0.2, 0.15, -0.05, -0.3, 0.4, 0.1),
    "qd": (1.2, -0.05, 0.1, -1.0, 0.5, 0.8, 1.5, -2.0, -0.3),
    "tau": (10.0, -20.0, 30.0, -5.0, 8.0, -2.0),
    "fext": (-15.0, 300.0, 10.0, 400.0, 0.0, 0.0, 0.0, 0.0),
}


def body_arg_docs() -> dict[str, ArgDoc]:
    """Documentation of the inputs and outputs of :func:`eom.functions.body_functions`."""
    from eom.derive import CONTACT_FORCES, COORDINATE_UNITS, COORDINATES, JOINTS, SEGMENTS

    def coords(suffix: str, unit_suffix: str) -> tuple[tuple[str, str], ...]:
        return tuple((n + suffix, u + unit_suffix) for n, u in zip(COORDINATES, COORDINATE_UNITS))

    gen_units = tuple((n, "N" if u == "m" else "N m") for n, u in zip(COORDINATES, COORDINATE_UNITS))
    xy = [f"{s}_{a}" for s in SEGMENTS for a in ("x", "y")]
    return {
        "q": ArgDoc("generalized coordinates: hip position, HAT pitch, joint angles", coords("", "")),
        "qd": ArgDoc("generalized velocities, ordered as q", coords("_d", "/s")),
        "qdd": ArgDoc("generalized accelerations, ordered as q", coords("_dd", "/s^2")),
        "tau": ArgDoc("joint torques, + in the + direction of the joint angle, on the distal segment",
                      tuple((n, "N m") for n in JOINTS)),
        "fext": ArgDoc("external (ground) forces in world axes at the heel and ball points",
                       tuple((n, "N") for n in CONTACT_FORCES)),
        "M": ArgDoc("mass matrix (symmetric positive definite), rows and columns ordered as q; "
                    "units kg, kg m or kg m^2"),
        "F": ArgDoc("generalized forces (gravity, velocity terms, tau, fext), ordered as q", gen_units),
        "residual": ArgDoc("generalized force on x, y, pitch needed for qdd (zero if the body can "
                           "make the motion unaided)", gen_units[:3]),
        "contact_points.pos": ArgDoc("heel and ball positions in the world",
                                     tuple((n, "m") for n in CONTACT_FORCES)),
        "contact_points.vel": ArgDoc("heel and ball velocities in the world",
                                     tuple((n, "m/s") for n in CONTACT_FORCES)),
        "com_pos": ArgDoc("segment centres of mass in the world", tuple((n, "m") for n in xy)),
        "com_vel": ArgDoc("segment centre-of-mass velocities", tuple((n, "m/s") for n in xy)),
        "angle": ArgDoc("absolute segment angles, counter-clockwise from the world axes",
                        tuple((s, "rad") for s in SEGMENTS)),
        "omega": ArgDoc("absolute segment angular velocities", tuple((s, "rad/s") for s in SEGMENTS)),
        "body_com.pos": ArgDoc("whole-body centre of mass", (("x", "m"), ("y", "m"))),
        "body_com.vel": ArgDoc("whole-body centre-of-mass velocity", (("x", "m/s"), ("y", "m/s"))),
        "kinetic": ArgDoc("kinetic energy", (("kinetic", "J"),)),
        "potential": ArgDoc("gravitational potential energy (zero at y = 0)", (("potential", "J"),)),
    }


_BODY_FN_DOCS = {
    "mass_forcing": "Equations of motion M(q) qdd = F(q, qd, tau, fext).",
    "forward_dynamics": "Accelerations qdd = M^-1 F (unrolled Cholesky solve).",
    "inverse_dynamics": "Joint torques (and residual force on the floating base) for a given qdd.",
    "contact_points": "Heel and ball contact points of both feet.",
    "segment_kinematics": "Centre-of-mass position/velocity and angle/angular velocity of each segment.",
    "body_com": "Whole-body centre of mass.",
    "energy": "Kinetic and potential energy.",
}


def export_body(out_dir: Path, basename: str = "body") -> list[Path]:
    """Export all body functions (:func:`eom.functions.body_functions`) with the
    ``forward_dynamics`` example driver; returns the paths written."""
    import eom.derive
    from eom.functions import body_functions
    from eom.params import BODY_PARAMS

    fns = body_functions()
    B = _macro(basename)
    conventions = re.sub(r"``|\*\*|:data:`|`", "", eom.derive.__doc__ or "")
    description = ("Planar 7-segment, 9-DoF human body (Endo & Herr 2014), equations of motion "
                   "derived with SymPy (Kane's method).\nEvery function takes the parameter "
                   "vector p as its last input.\n\nConventions (from eom/derive.py):\n\n" + conventions)
    comment = ("Inputs (SI units): q, qd, tau, fext below (EXAMPLE_INPUTS in eom/export.py), "
               f"p = {B}_P_NOMINAL.\n" + "\n".join(f"  {k} = {list(v)}" for k, v in EXAMPLE_INPUTS.items()))
    driver = driver_source(fns["forward_dynamics"], basename, {**EXAMPLE_INPUTS, "p": f"{B}_P_NOMINAL"},
                           comment)
    return export_c(fns, out_dir, basename, description=description, arg_docs=body_arg_docs(),
                    param_table=[(s.name, s.unit, s.description, s.nominal) for s in BODY_PARAMS],
                    fn_docs=_BODY_FN_DOCS, driver=driver)


def export_cli(export, prog: str, description: str, default_basename: str,
               argv: Sequence[str] | None = None) -> int:
    """Command line shared by the exports: ``--out DIR [--basename NAME]``; runs
    ``export(out, basename)`` and prints the files written."""
    from neuromech.cli import Parser, name_stem, output_folder, run

    ap = Parser(prog=prog, description=description)
    ap.add_argument("--out", required=True, help="output folder (created if needed)")
    ap.add_argument("--basename", default=default_basename,
                    help=f"C file basename and prefix of every exported C function (<basename>_<function>), "
                         f"a C identifier (default: {default_basename})")

    def body() -> int:
        a = ap.parse_args(argv)
        out = output_folder("--out", a.out)
        basename = name_stem("--basename", a.basename, identifier=True)
        for path in export(out, basename):
            print(path)
        return 0

    return run(prog, body)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: export the body as standalone C and print the files written."""
    return export_cli(export_body, "python -m eom.export", __doc__.splitlines()[0], "body", argv)


if __name__ == "__main__":
    raise SystemExit(main())
