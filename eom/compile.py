"""Compile CasADi functions to a shared library through C code generation, with a cache.

``load_or_build(name, builder, sources)`` returns ``{function name: casadi.Function}``:

1. A key is hashed from ``name``, the contents of the ``sources`` files (the model
   definition; the model's own files as the process imported them, :func:`source_bytes`),
   ``extra`` settings, the CasADi/SymPy/Python versions, the compiler's
   version string and flags.  A change to any of them gives a new key, i.e. a rebuild.
2. On a hit, the functions are loaded from ``<cache>/<name>-<key>/lib<name>.so`` with
   ``casadi.external`` -- no symbolic work at all.
3. On a miss, one line on stderr says so (:func:`progress`); ``builder()`` makes the SX
   functions, one ``CodeGenerator`` writes one C file,
   the system compiler builds it with optimisation on, and the folder is moved into place
   with one atomic ``rename`` while holding an exclusive file lock, so two processes that
   build the same key at once neither corrupt nor duplicate the entry.
4. Without a working C compiler (or with ``backend="vm"``), a warning is issued and the
   functions run in CasADi's virtual machine (serialised into the cache as well).

The cache folder is ``$NEUROMECH_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/neuromech``,
else ``~/.cache/neuromech``.  The compiler is ``$CC`` if set, else ``gcc`` or ``cc``; its
flags ``$NEUROMECH_CFLAGS`` if set, else ``-O2`` (see :func:`default_flags`).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

import casadi as ca

CFLAGS: tuple[str, ...] = ("-O2", "-fPIC", "-shared")


def default_flags() -> tuple[str, ...]:
    """Compiler flags: ``$NEUROMECH_CFLAGS`` (space separated, ``-fPIC -shared`` added) if
    set, e.g. ``"-O3 -march=native"`` for code tuned to this CPU, else :data:`CFLAGS`.  The
    flags are part of the cache key."""
    env = os.environ.get("NEUROMECH_CFLAGS", "").split()
    return tuple(env) + ("-fPIC", "-shared") if env else CFLAGS
Backend = str  # "auto" | "c" | "vm"


class CompilerError(RuntimeError):
    """The C compiler failed; the message holds its command and stderr."""


def cache_dir() -> Path:
    """The folder holding compiled models (created on demand)."""
    env = os.environ.get("NEUROMECH_CACHE_DIR")
    if env:
        root = Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = Path(base) / "neuromech"
    root.mkdir(parents=True, exist_ok=True)
    return root


def find_compiler() -> str | None:
    """Path of the C compiler to use, or None if none is found."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    return shutil.which("gcc") or shutil.which("cc")


def _compiler_id(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else cc
    except (OSError, subprocess.SubprocessError):
        return cc


#: The model's own source files (``eom/*.py``, ``neuromech/*.py``) as they were when this module was
#: first imported, i.e. as the process loaded the model: a key hashes these, not the files as they are
#: at build time, so a process started before a source was edited (a long fit left running while its
#: user changes the model) keeps building and loading the functions of the model it has in memory,
#: and never loads a library built from the edited files (whose parameter or state vector may have
#: another length).  Other source files are read when the key is built.
_IMPORTED_SOURCES: dict[str, bytes] = {
    str(f.resolve()): f.read_bytes()
    for pkg in ("eom", "neuromech") for f in sorted((Path(__file__).resolve().parent.parent / pkg).glob("*.py"))}


def model_digest() -> str:
    """A hash of :data:`_IMPORTED_SOURCES`: two processes with the same digest run the same model
    (a search's workers check theirs against their parent's, :mod:`optim.backends`)."""
    h = hashlib.sha256()
    for name in sorted(_IMPORTED_SOURCES):
        h.update(name.rsplit("/", 1)[-1].encode())
        h.update(_IMPORTED_SOURCES[name])
    return h.hexdigest()[:20]


def source_bytes(path: str | Path) -> bytes:
    """The contents of ``path`` for :func:`build_key`: a model source as it was imported
    (:data:`_IMPORTED_SOURCES`), any other file as it is now."""
    key = str(Path(path).resolve())
    return _IMPORTED_SOURCES[key] if key in _IMPORTED_SOURCES else Path(path).read_bytes()


def build_key(name: str, sources: Iterable[str | Path], extra: dict | None = None,
              cc: str | None = None, flags: Iterable[str] = CFLAGS) -> str:
    """Hash of everything that defines a compiled model (see module docstring)."""
    h = hashlib.sha256()
    import sympy  # local: only its version matters here

    for part in (name, ca.__version__, sympy.__version__, sys.version, platform.machine(),
                 _compiler_id(cc) if cc else "vm", " ".join(flags),
                 json.dumps(extra or {}, sort_keys=True, default=str)):
        h.update(part.encode())
        h.update(b"\0")
    for src in sorted(str(s) for s in sources):
        h.update(src.rsplit("/", 1)[-1].encode())
        h.update(source_bytes(src))
        h.update(b"\0")
    return h.hexdigest()[:20]


def compile_c(c_file: Path, lib_file: Path, cc: str, flags: Iterable[str] = CFLAGS) -> None:
    """Compile one C file to a shared library; raise CompilerError with stderr on failure."""
    cmd = [cc, *flags, str(c_file), "-o", str(lib_file), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise CompilerError(f"C compilation failed: {' '.join(cmd)}\n{res.stderr}")


#: CasADi's scalar helpers, made ``static inline`` in the generated C: as CasADi writes them they
#: have external linkage, so in a ``-fPIC`` library every ``fmax``/``fmin``/``sq``/``sign`` of the
#: step is a call through the PLT (and ``fmax``/``fmin`` a second call into libm): ~280 calls per
#: walker step, ~15 % of its time.  ``fmax``/``fmin`` become the comparisons that x86-64 glibc's
#: ``fmax``/``fmin`` make (``maxsd``/``minsd`` for ordered arguments, so the same result bit for bit,
#: signed zeros included; the non-NaN argument if one is NaN, as C99 requires).
_INLINE_HELPERS = (
    ("\ncasadi_real casadi_fabs(", "\nstatic inline casadi_real casadi_fabs("),
    ("\ncasadi_real casadi_fmax(", "\nstatic inline casadi_real casadi_fmax("),
    ("\ncasadi_real casadi_fmin(", "\nstatic inline casadi_real casadi_fmin("),
    ("\ncasadi_real casadi_sign(", "\nstatic inline casadi_real casadi_sign("),
    ("\ncasadi_real casadi_sq(", "\nstatic inline casadi_real casadi_sq("),
    ("\nvoid casadi_copy(", "\nstatic inline void casadi_copy("),
    ("  return fmax(x, y);\n", "  return (x > y || y != y) ? x : y;\n"),
    ("  return fmin(x, y);\n", "  return (x < y || y != y) ? x : y;\n"),
)


#: Every generated function also compiled for AVX (``target_clones``; the library picks the
#: version for the CPU it runs on when it is loaded): the VEX encoding's three-operand arithmetic
#: saves the register copies and spills of the long straight-line step, ~10 % of its time.  No
#: FMA (not part of ``avx``), so the results are those of the baseline x86-64 code, bit for bit.
#: GCC on x86-64 Linux with glibc only (``target_clones`` needs ifunc); elsewhere the macro is empty.
_CLONES = """
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && defined(__GLIBC__)
#define NEUROMECH_CLONES __attribute__((target_clones("avx", "default")))
#else
#define NEUROMECH_CLONES
#endif
"""


def _inline_helpers(c_file: Path) -> None:
    """Apply :data:`_INLINE_HELPERS` and :data:`_CLONES` to a generated file (helpers CasADi did
    not emit, or wrote differently, are left as they are)."""
    text = c_file.read_text()
    for old, new in _INLINE_HELPERS:
        text = text.replace(old, new, 1)
    first = text.find("\nstatic int casadi_f")
    if first >= 0:
        text = text[:first] + "\n" + _CLONES + text[first:].replace("\nstatic int casadi_f",
                                                                    "\nNEUROMECH_CLONES static int casadi_f")
    c_file.write_text(text)


def generate_c(fns: dict[str, ca.Function], folder: Path, basename: str) -> Path:
    """Write all functions into one C file ``folder/basename.c`` (plus a header), with CasADi's
    scalar helpers inlined (:data:`_INLINE_HELPERS`)."""
    gen = ca.CodeGenerator(f"{basename}.c", {"with_header": True, "casadi_real": "double"})
    for f in fns.values():
        gen.add(f)
    gen.generate(str(folder) + os.sep)
    _inline_helpers(folder / f"{basename}.c")
    return folder / f"{basename}.c"


#: rough first-build times (s) quoted by :func:`progress` (measured on a laptop core)
BUILD_SECONDS = {"walker": 30, "body": 10}


def progress(name: str, kind: str) -> None:
    """One line on stderr before an actual build (a cache miss): what is compiled and about how
    long it takes, so a first run is not silent; ``$NEUROMECH_QUIET_BUILD=1`` turns it off."""
    if os.environ.get("NEUROMECH_QUIET_BUILD"):
        return
    eta = BUILD_SECONDS.get(name)
    how = f"first run, ~{eta} s" if eta else "first run"
    what = "compiling" if kind == "c" else "building (virtual machine)"
    try:
        print(f"{what} the {name} ({how}; cached in {cache_dir()}) ...", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # no usable stderr
        pass


def _load(folder: Path, meta: dict) -> dict[str, ca.Function]:
    if meta["backend"] == "c":
        lib = str(folder / meta["library"])
        return {k: ca.external(fname, lib) for k, fname in meta["functions"].items()}
    return {k: ca.Function.load(str(folder / f"{k}.casadi")) for k in meta["functions"]}


def load_or_build(
    name: str,
    builder: Callable[[], dict[str, ca.Function]],
    sources: Iterable[str | Path],
    extra: dict | None = None,
    backend: Backend = "auto",
    flags: Iterable[str] | None = None,
    verbose: bool = False,
) -> dict[str, ca.Function]:
    """Return the functions of model ``name``, compiled and cached (see module docstring).

    ``backend``: ``"c"`` requires a compiler, ``"vm"`` never compiles, ``"auto"`` compiles
    when a compiler is found and falls back to the VM with a warning otherwise.
    """
    if backend not in ("auto", "c", "vm"):
        raise ValueError(f"backend must be 'auto', 'c' or 'vm', got {backend!r}")
    flags = tuple(flags) if flags is not None else default_flags()
    cc = None if backend == "vm" else find_compiler()
    if cc is None and backend == "c":
        raise CompilerError("backend='c' asked for, but no C compiler was found (set $CC)")
    if cc is None and backend == "auto":
        warnings.warn("no C compiler found (gcc/cc/$CC): running the model in CasADi's "
                      "virtual machine, which is much slower", RuntimeWarning, stacklevel=2)
    kind = "c" if cc else "vm"
    key = build_key(name, sources, extra, cc, flags)
    root = cache_dir()
    folder = root / f"{name}-{kind}-{key}"
    meta_file = folder / "meta.json"
    if meta_file.exists():
        return _load(folder, json.loads(meta_file.read_text()))

    with open(root / f".{name}-{kind}-{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if meta_file.exists():  # built by another process while we waited
            return _load(folder, json.loads(meta_file.read_text()))
        progress(name, kind)
        t0 = time.perf_counter()
        fns = builder()
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=root))
        meta = {"name": name, "key": key, "backend": kind,
                "functions": {k: f.name() for k, f in fns.items()}}
        try:
            for k, f in fns.items():
                f.save(str(tmp / f"{k}.casadi"))
            if cc:
                c_file = generate_c(fns, tmp, name)
                meta["library"] = f"lib{name}.so"
                compile_c(c_file, tmp / meta["library"], cc, flags)
                meta["compiler"] = _compiler_id(cc)
                meta["flags"] = list(flags)
            meta["build_seconds"] = time.perf_counter() - t0
            (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
            os.rename(tmp, folder)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        if verbose:
            print(f"built {name} ({kind}) in {meta['build_seconds']:.2f} s -> {folder}")
    return _load(folder, meta)
