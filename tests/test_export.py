"""Standalone C export (eom.export): build the example with a plain C compiler and compare
its output with the Python (CasADi) body functions."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from eom.compile import find_compiler
from eom.export import EXAMPLE_INPUTS, ArgDoc, build_command, export_body, export_c
from eom.functions import BODY_FUNCTION_NAMES, body_functions
from eom.params import BODY_PARAM_NAMES, BODY_PARAMS, nominal_body_params

FILES = ("body.c", "body.h", "body_doc.h", "example_body.c", "Makefile", "README.txt")


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export")
    written = export_body(out)
    assert sorted(p.name for p in written) == sorted(FILES)
    return out


def _compile_and_run(folder: Path, basename: str = "body") -> list[float]:
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    cmd = build_command(basename, cc)  # no -I/-L to CasADi: only the exported files and libm
    res = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(folder / "example")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return [float(line) for line in run.stdout.split()]


def test_example_matches_python(exported: Path) -> None:
    values = np.array(_compile_and_run(exported))
    fd = body_functions()["forward_dynamics"]
    ref = np.array(fd(*(EXAMPLE_INPUTS[k] for k in ("q", "qd", "tau", "fext")),
                      nominal_body_params())).ravel()
    assert values.shape == ref.shape == (9,)
    assert np.all(np.abs(ref) > 1e-3)  # a state with no near-zero component: relative test is sound
    np.testing.assert_allclose(values, ref, rtol=1e-12, atol=0)


def test_build_command_documented(exported: Path) -> None:
    cmd = "gcc -O2 -o example example_body.c body.c -lm"
    assert " ".join(build_command("body")) == cmd
    assert cmd in (exported / "README.txt").read_text()
    assert cmd in (exported / "body_doc.h").read_text()
    assert "casadi" not in " ".join(build_command("body")).lower()
    assert "#include <casadi" not in (exported / "body.c").read_text()


def test_doc_header(exported: Path) -> None:
    doc = (exported / "body_doc.h").read_text()
    table = doc[doc.index("PARAMETER VECTOR p"):]
    for spec in BODY_PARAMS:
        row = re.search(rf"BODY_P_{spec.name.upper()}\s+{spec.name}\s+{re.escape(spec.unit)}\s+(\S+)  (.*)",
                        table)
        assert row, spec.name
        assert float(row.group(1)) == spec.nominal and row.group(2) == spec.description
    # index macros and nominal values
    idx = dict(re.findall(r"#define BODY_P_(\w+) (\d+)", doc))
    assert {k: int(v) for k, v in idx.items() if k != "NOMINAL"} == {
        n.upper(): i for i, n in enumerate(BODY_PARAM_NAMES)}
    assert re.search(rf"#define BODY_N_P {len(BODY_PARAMS)}\b", doc)
    arr = re.search(r"BODY_P_NOMINAL\[BODY_N_P\] = \{([^}]*)\}", doc)
    assert arr
    nominal = np.array([float(v) for v in arr.group(1).split(",")])
    np.testing.assert_array_equal(nominal, nominal_body_params())
    # every function, its C entry points and documented inputs/outputs
    assert "(undocumented)" not in doc
    for name in (f"body_{n}" for n in BODY_FUNCTION_NAMES):
        assert f"int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, " \
               "casadi_real* w, int mem);" in doc
        assert f"{name}_work()" in doc and f"{name}_incref" in doc
    assert "q[2] = pitch (rad)" in doc and "fext[3] = ball_r_y (N)" in doc
    assert "#define BODY_Q_PITCH 2" in doc


def test_generic_export_validates(tmp_path: Path) -> None:
    x = ca.SX.sym("x", 2)
    f = ca.Function("twice", [x], [2 * x], ["x"], ["y"])
    with pytest.raises(ValueError, match="element docs"):
        export_c({"twice": f}, tmp_path, "t", description="", param_table=[],
                 arg_docs={"x": ArgDoc("input", (("a", "m"),))})
    with pytest.raises(ValueError, match="C identifier"):
        export_c({"twice": f}, tmp_path, "not-ok", description="", arg_docs={}, param_table=[])
    paths = export_c({"twice": f}, tmp_path, "t", description="doubles", param_table=[],
                     arg_docs={"x": ArgDoc("input", (("a", "m"), ("b", "s")))})
    assert [p.name for p in paths] == ["t.c", "t.h", "t_doc.h"]
    assert "#define T_X_B 1" in (tmp_path / "t_doc.h").read_text()


def test_cli(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    env = {**os.environ, "NEUROMECH_CACHE_DIR": os.environ.get("NEUROMECH_CACHE_DIR", str(tmp_path))}
    res = subprocess.run([sys.executable, "-m", "eom.export", "--out", str(out)],
                         capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    printed = {Path(line).name for line in res.stdout.split()}
    assert printed == set(FILES)
    assert all((out / name).is_file() for name in FILES)


def test_body_basename_prefixes_every_exported_symbol_and_shared_library_matches_python(tmp_path: Path) -> None:
    import ctypes

    from eom.export import shared_library_command

    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    export_body(tmp_path, "mybody")
    subprocess.run(shared_library_command("mybody", cc), cwd=tmp_path, check=True)
    nm = subprocess.run(["nm", "-D", "--defined-only", "libmybody.so"], cwd=tmp_path, capture_output=True,
                        text=True, check=True)
    symbols = [line.split()[-1] for line in nm.stdout.splitlines() if line.strip()]
    assert "mybody_forward_dynamics" in symbols and "mybody_energy_work" in symbols
    assert [s for s in symbols if not s.startswith("mybody_")] == []
    assert "make lib" in (tmp_path / "README.txt").read_text()
    lib = ctypes.CDLL(str(tmp_path / "libmybody.so"))
    dp = ctypes.POINTER(ctypes.c_double)
    ins = [np.array(EXAMPLE_INPUTS[k], float) for k in ("q", "qd", "tau", "fext")] + [nominal_body_params()]
    qdd = np.zeros(9)
    arg = (dp * 5)(*(a.ctypes.data_as(dp) for a in ins))
    res = (dp * 1)(qdd.ctypes.data_as(dp))
    assert lib.mybody_forward_dynamics(arg, res, None, (ctypes.c_double * 1024)(), 0) == 0
    ref = np.array(body_functions()["forward_dynamics"](*ins)).ravel()
    np.testing.assert_allclose(qdd, ref, rtol=1e-12, atol=0)
