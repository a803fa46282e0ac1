"""The compile cache: hits skip the build, any change rebuilds, concurrent builders do not
corrupt it, and without a compiler the CasADi VM is used with a warning."""

import ctypes
import ctypes.util
import json
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest

from eom import compile as cc


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NEUROMECH_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _toy_builder(calls: list):
    def build():
        calls.append(1)
        x = ca.SX.sym("x", 3)
        return {"f": ca.Function("toy_f", [x], [ca.sin(x) * ca.sumsqr(x)], ["x"], ["y"])}
    return build


def _src(tmp_path, text="v1"):
    p = tmp_path / "model_def.py"
    p.write_text(text)
    return p


def test_second_load_is_a_cache_hit_with_compiled_code(cache, tmp_path):
    calls = []
    src = _src(tmp_path)
    f1 = cc.load_or_build("toy", _toy_builder(calls), [src], backend="c")["f"]
    f2 = cc.load_or_build("toy", _toy_builder(calls), [src], backend="c")["f"]
    assert calls == [1]
    assert f2.is_a("External") or "External" in str(f2)
    x = np.array([0.1, -0.4, 2.0])
    np.testing.assert_allclose(np.array(f2(x)).ravel(), np.sin(x) * x.dot(x), rtol=1e-15)
    np.testing.assert_array_equal(np.array(f1(x)), np.array(f2(x)))


def test_changing_a_source_file_or_setting_rebuilds(cache, tmp_path):
    calls = []
    src = _src(tmp_path, "v1")
    cc.load_or_build("toy", _toy_builder(calls), [src], backend="c")
    src.write_text("v2")
    cc.load_or_build("toy", _toy_builder(calls), [src], backend="c")
    cc.load_or_build("toy", _toy_builder(calls), [src], extra={"dt": 1e-3}, backend="c")
    cc.load_or_build("toy", _toy_builder(calls), [src], extra={"dt": 1e-3}, backend="c",
                     flags=("-O1", "-fPIC", "-shared"))
    assert len(calls) == 4
    assert len([d for d in cache.iterdir() if d.is_dir() and not d.name.startswith(".")]) == 4


def test_two_processes_building_at_once_give_one_valid_entry(cache, tmp_path):
    # a tiny function whose build takes a while (a sleep, not a big expression: the property is
    # the lock, not the compiler); both processes meet at a barrier first, so the second one
    # asks for the entry while the first is building it
    src = _src(tmp_path)
    log = tmp_path / "builds.log"
    script = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        import casadi as ca, numpy as np
        from eom.compile import load_or_build
        me, other = Path({str(tmp_path)!r}) / f"ready{{sys.argv[1]}}", Path({str(tmp_path)!r}) / f"ready{{sys.argv[2]}}"
        me.touch()
        t_end = time.monotonic() + 60
        while not other.exists() and time.monotonic() < t_end:
            time.sleep(0.005)
        def build():
            with open({str(log)!r}, "a") as fh:
                fh.write("built\\n")
            time.sleep(1.5)
            x = ca.SX.sym("x", 3)
            return {{"f": ca.Function("race_f", [x], [ca.sin(x) + ca.cos(2 * x)])}}
        t0 = time.time()
        f = load_or_build("race", build, [{str(src)!r}], backend="c")["f"]
        print(t0, float(f(np.array([0.1, 0.2, 0.3]))[1]))
    """)
    procs = [subprocess.Popen([sys.executable, "-c", script, str(i), str(1 - i)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    (t0a, va), (t0b, vb) = (o[0].split() for o in outs)
    assert abs(float(t0a) - float(t0b)) < 1.0  # both asked while the first build was running
    assert va == vb and float(va) == pytest.approx(np.sin(0.2) + np.cos(0.4), rel=1e-12)
    assert log.read_text().count("built") == 1
    entries = [d for d in cache.iterdir() if d.is_dir()]
    assert len(entries) == 1 and (entries[0] / "meta.json").exists()


def test_without_compiler_warns_and_uses_the_vm(cache, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/compiler")
    calls = []
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        f = cc.load_or_build("toy", _toy_builder(calls), [_src(tmp_path)])["f"]
    assert not f.is_a("External")
    x = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(np.array(f(x)).ravel(), np.sin(x) * 14.0, rtol=1e-15)
    with pytest.raises(cc.CompilerError, match="no C compiler"):
        cc.load_or_build("toy", _toy_builder(calls), [_src(tmp_path)], backend="c")


def test_compiler_failure_reports_stderr_and_leaves_no_entry(cache, tmp_path):
    with pytest.raises(cc.CompilerError, match="not-a-flag"):
        cc.load_or_build("toy", _toy_builder([]), [_src(tmp_path)], backend="c",
                         flags=("-O2", "-fPIC", "-shared", "--not-a-flag"))
    assert [d for d in cache.iterdir() if d.is_dir()] == []


def test_cache_dir_follows_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("NEUROMECH_CACHE_DIR", str(tmp_path / "a"))
    assert cc.cache_dir() == tmp_path / "a"
    monkeypatch.delenv("NEUROMECH_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cc.cache_dir() == tmp_path / "xdg" / "neuromech"


def test_bad_backend_is_rejected(cache, tmp_path):
    with pytest.raises(ValueError, match="backend"):
        cc.load_or_build("toy", _toy_builder([]), [_src(tmp_path)], backend="gpu")


def test_flags_from_environment_are_used_and_keyed(cache, tmp_path, monkeypatch):
    calls = []
    src = _src(tmp_path)
    cc.load_or_build("toy", _toy_builder(calls), [src], backend="c")
    monkeypatch.setenv("NEUROMECH_CFLAGS", "-O1")
    assert cc.default_flags() == ("-O1", "-fPIC", "-shared")
    cc.load_or_build("toy", _toy_builder(calls), [src], backend="c")
    assert len(calls) == 2
    metas = [json.loads((d / "meta.json").read_text()) for d in cache.iterdir() if d.is_dir()]
    assert sorted(m["flags"][0] for m in metas) == ["-O1", "-O2"]


def test_python_m_eom_builds_and_prints_the_body_summary():
    res = subprocess.run([sys.executable, "-m", "eom"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "forward_dynamics" in res.stdout and "External" in res.stdout
    assert "mass 80.00 kg" in res.stdout


def test_generated_helpers_are_inline_and_fmax_fmin_keep_their_results(tmp_path):
    # CasADi's scalar helpers are made static inline (no PLT call per fmax); the inline fmax/fmin
    # give libm's results, signed zeros and NaN arguments included
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("mm", [x, y], [ca.fmax(x, y), ca.fmin(x, y), ca.sign(x), x ** 2])
    c_file = cc.generate_c({"mm": f}, tmp_path, "mm")
    text = c_file.read_text()
    for helper in ("fmax", "fmin", "sign", "sq"):
        assert f"static inline casadi_real casadi_{helper}(" in text
    assert "return fmax(" not in text and "return fmin(" not in text
    compiler = cc.find_compiler() or pytest.skip("no C compiler")
    cc.compile_c(c_file, tmp_path / "libmm.so", compiler)
    g = ca.external("mm", str(tmp_path / "libmm.so"))
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    for name in ("fmax", "fmin"):
        getattr(libm, name).restype, getattr(libm, name).argtypes = ctypes.c_double, [ctypes.c_double] * 2
    vals = [0.0, -0.0, 1.5, -2.0, np.inf, -np.inf, np.nan]
    for a in vals:
        for b in vals:
            got = [float(v) for v in g(a, b)]
            want = [libm.fmax(a, b), libm.fmin(a, b), -1.0 if a < 0 else 1.0 if a > 0 else a, a * a]
            for u, v in zip(got, want):
                assert (np.isnan(u) and np.isnan(v)) or (u == v and np.signbit(u) == np.signbit(v)), (a, b, got, want)


def test_a_build_says_so_on_stderr_once_and_a_cache_hit_is_silent(cache, tmp_path, capsys):
    src = _src(tmp_path)
    cc.load_or_build("walker", _toy_builder([]), [src], backend="c")
    first = capsys.readouterr().err.splitlines()
    assert len(first) == 1 and first[0].startswith("compiling the walker (first run, ~30 s;")
    cc.load_or_build("walker", _toy_builder([]), [src], backend="c")
    assert capsys.readouterr().err == ""


def test_a_model_source_edited_after_import_keeps_the_running_processs_key(monkeypatch):
    """A process keys its compiled model by the sources it imported: a model file edited on disk
    while a long fit runs (here: every read of neuromech/walker.py returns the edited text) must not
    change that process's key, or it would load a library built from the edited file (session 11:
    two participants' fits loaded a walker with one more parameter than their own and failed every
    evaluation).  A file outside the model is still read as it is."""
    from pathlib import Path

    walker = Path(cc.__file__).resolve().parent.parent / "neuromech" / "walker.py"
    key = cc.build_key("walker", [walker])
    real = Path.read_bytes

    def edited(self):
        data = real(self)
        return data + b"\n# edited\n" if self.name == "walker.py" else data

    monkeypatch.setattr(Path, "read_bytes", edited)
    assert walker.read_bytes() != cc._IMPORTED_SOURCES[str(walker)]  # the disk "changed"
    assert cc.build_key("walker", [walker]) == key
    monkeypatch.setattr(cc, "_IMPORTED_SOURCES", {})  # without the snapshot the edit would change it
    assert cc.build_key("walker", [walker]) != key
