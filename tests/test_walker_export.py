"""The walker exported as standalone C for a body and its parameters: builds with gcc and libm
only, its driver's CSV equals the Python simulation of the same inputs, it stops at a fall and
says so, every exported symbol carries the basename, and the shared library called through
ctypes equals the Python functions."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from eom.compile import find_compiler
from eom.export import build_command, shared_library_command
from neuromech.export import export_walker, main
from neuromech.inputs import load_body, load_params
from neuromech.params import ALL_PARAMS, nominal_params
from neuromech.runner import simulate
from neuromech.walker import SimConfig, output_function, output_layout, state_layout, step_function

ROOT = Path(__file__).resolve().parents[1]
WBDS01 = ["--participant", "WBDS01", "--params", str(ROOT / "results" / "WBDS01" / "optimum.json")]


def _compiler() -> str:
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    return cc


def _quick(cmd: list[str]) -> list[str]:
    """``cmd`` without optimisation (8 x faster to build; the same IEEE arithmetic on x86-64)."""
    return [c for c in cmd if c != "-O2"] + ["-O0"]


def _build_and_run(out: Path, seconds: float, basename: str = "walker",
                   quick: bool = False) -> tuple[np.ndarray, list[str], str]:
    cmd = build_command(basename, _compiler())
    subprocess.run(_quick(cmd) if quick else cmd, cwd=out, check=True)
    run = subprocess.run(["./example", str(seconds)], cwd=out, check=True, capture_output=True, text=True)
    data = np.loadtxt(out / f"{basename}.csv", delimiter=",", skiprows=1, ndmin=2)
    header = (out / f"{basename}.csv").read_text().splitlines()[0].split(",")
    return data, header, run.stdout


def _wbds01() -> np.ndarray:
    return load_params(ROOT / "results" / "WBDS01" / "optimum.json", load_body("WBDS01"))


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    _compiler()
    out = tmp_path_factory.mktemp("walker_c")
    assert main(["--out", str(out), *WBDS01]) == 0
    return out


def _assert_same_as_python(data: np.ndarray, p: np.ndarray, seconds: float) -> None:
    res = simulate(p, seconds)
    assert data.shape == (len(res.t), 1 + 18 + output_layout().size)
    np.testing.assert_allclose(data[:, 0], res.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data[:, 1:19], res.X[:, :18], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(data[:, 19:], res.Y, rtol=1e-12, atol=1e-12)


def test_exported_wbds01_walker_matches_python_for_2_s(exported):
    data, header, stdout = _build_and_run(exported, 2.0)
    assert header[0] == "time [s]" and "hip_r [rad]" in header
    assert "walked 4000 steps" in stdout
    _assert_same_as_python(data, _wbds01(), 2.0)


@pytest.mark.slow
def test_exported_wbds01_walker_matches_python_for_20_s(exported):
    data, _, stdout = _build_and_run(exported, 20.0)
    assert "walked 40000 steps" in stdout
    _assert_same_as_python(data, _wbds01(), 20.0)


def test_driver_stops_at_the_fall_and_says_so(tmp_path):
    part = load_body(1)
    p = load_params(None, part)  # participant 1 on the nominal values falls at ~2.3 s
    export_walker(tmp_path, p=p, source="participant p01, nominal values")
    data, _, stdout = _build_and_run(tmp_path, 5.0, quick=True)
    res = simulate(p, 5.0)
    assert res.status == "fell"
    assert "fell (hip too low" in stdout and f"t = {res.t_end:.4f} s" in stdout
    assert data[-1, 0] == pytest.approx(res.t_end, abs=1e-12)  # the failing step, not the grid
    _assert_same_as_python(data, p, 5.0)


def test_readme_names_the_command_and_the_csv(exported):
    text = (exported / "README.txt").read_text()
    assert "python -m neuromech.export" in text and "eom.export" not in text
    assert "writes walker.csv" in text and "one number per line" not in text
    assert " ".join(shared_library_command("walker")) in text
    doc = (exported / "walker_doc.h").read_text()
    assert "WBDS01" in doc and "optimum.json" in doc


def test_exported_header_documents_every_parameter_and_state(exported):
    doc = (exported / "walker_doc.h").read_text()
    for s in ALL_PARAMS:
        assert f" {s.name} " in doc
    for name in ("hip_r (rad)", "act_APF_r", "buf_pitch", "E_met_kr_APF_r"):
        assert name in doc
    assert "WALKER_P_NOMINAL" in doc
    nominal = doc.split("WALKER_P_NOMINAL[WALKER_N_P] = {")[1].split("}")[0]
    values = np.array([float(v) for v in nominal.replace("\n", " ").split(",") if v.strip()])
    np.testing.assert_array_equal(values, nominal_params())


def _exported_symbols(lib: Path) -> list[str]:
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
    return [line.split()[-1] for line in out.stdout.splitlines() if line.strip()]


def test_basename_prefixes_every_exported_symbol(tmp_path):
    cc = _compiler()
    assert main(["--out", str(tmp_path), "--basename", "gait", *WBDS01]) == 0
    subprocess.run(_quick(shared_library_command("gait", cc)), cwd=tmp_path, check=True)
    symbols = _exported_symbols(tmp_path / "libgait.so")
    assert "gait_step" in symbols and "gait_outputs_work" in symbols
    assert [s for s in symbols if not s.startswith("gait_")] == []
    text = (tmp_path / "example_gait.c").read_text() + (tmp_path / "gait_doc.h").read_text()
    assert "walker_step" not in text and "gait_step(" in text


class _Caller:
    """One CasADi-generated C function of a shared library, called through ctypes with NumPy
    arrays (the calling convention of the exported ``_doc.h``)."""

    def __init__(self, lib: ctypes.CDLL, name: str, n_out_values: list[int]) -> None:
        self.f = getattr(lib, name)
        self.f.restype = ctypes.c_int
        sz = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{name}_work")(*(ctypes.byref(v) for v in sz))
        self.sz_arg, self.sz_res, self.sz_iw, self.sz_w = (v.value for v in sz)
        self.n_out = n_out_values

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        dp = ctypes.POINTER(ctypes.c_double)
        ins = [np.ascontiguousarray(a, dtype=float) for a in args]
        outs = [np.zeros(n) for n in self.n_out]
        arg = (dp * max(self.sz_arg, 1))(*(a.ctypes.data_as(dp) for a in ins))
        res = (dp * max(self.sz_res, 1))(*(o.ctypes.data_as(dp) for o in outs))
        iw = (ctypes.c_longlong * (self.sz_iw + 1))()
        w = (ctypes.c_double * (self.sz_w + 1))()
        assert self.f(arg, res, iw, w, 0) == 0
        return outs


def test_shared_library_through_ctypes_matches_python(exported):
    cc = _compiler()
    subprocess.run(_quick(shared_library_command("walker", cc)), cwd=exported, check=True)
    lib = ctypes.CDLL(str(exported / "libwalker.so"))
    cfg = SimConfig()
    L, Y = state_layout(cfg), output_layout()
    step = _Caller(lib, "walker_step", [L.size])
    outputs = _Caller(lib, "walker_outputs", [Y.size])
    p = _wbds01()
    res = simulate(p, 0.05)
    x = res.X[0]
    for _ in range(cfg.substeps * 5):
        (x,) = step(x, p)
    np.testing.assert_array_equal(x, res.X[5])
    np.testing.assert_allclose(step(res.X[3], p)[0], np.array(step_function(cfg)(res.X[3], p)).ravel(),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(outputs(x, p)[0], np.array(output_function(cfg)(x, p)).ravel(),
                               rtol=1e-13, atol=1e-12)
