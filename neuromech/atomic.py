"""Folders written atomically: the outputs of a command are written into a temporary folder
beside their destination and moved in at the end, so the destination holds one complete set of
outputs (the previous or the new one), never a mix (``neuromech.simulate --out``,
``optim.nsga --results``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_folder", "install"]


@contextlib.contextmanager
def atomic_folder(out_dir: str | Path, output_files: tuple[str, ...]) -> Iterator[Path]:
    """A temporary folder beside ``out_dir`` to write into; on a normal exit its files are
    moved into ``out_dir`` (:func:`install`), on an exception (or a kill) ``out_dir`` is left as
    it was.  ``output_files``: the names a complete set of outputs may have."""
    out_dir = Path(out_dir)
    parent = out_dir.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    try:
        yield tmp
        install(tmp, out_dir, output_files)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def install(tmp: Path, out_dir: Path, output_files: tuple[str, ...]) -> None:
    """Move the finished files of ``tmp`` into ``out_dir`` (as :func:`neuromech.writers.write_outputs` does): a folder
    holding only files named in ``output_files`` is swapped for ``tmp`` (two renames), else the
    files are replaced one by one (each atomically) and stale ``output_files`` removed."""
    if out_dir.is_dir() and not any(out_dir.iterdir()):
        try:
            out_dir.rmdir()
        except OSError:
            pass
    if not out_dir.exists():
        os.rename(tmp, out_dir)
        return
    names = {p.name for p in out_dir.iterdir()}
    if names and names <= set(output_files) and all((out_dir / n).is_file() for n in names):
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.absolute().parent))
        try:
            os.rename(out_dir, old / "run")
        except OSError:  # e.g. the current directory: replace the files one by one below
            shutil.rmtree(old, ignore_errors=True)
        else:
            try:
                os.rename(tmp, out_dir)
            except OSError:
                os.rename(old / "run", out_dir)
                raise
            finally:
                shutil.rmtree(old, ignore_errors=True)
            return
    new = [p.name for p in tmp.iterdir()]
    for n in new:
        os.replace(tmp / n, out_dir / n)
    for n in output_files:
        if n not in new and (out_dir / n).is_file():
            (out_dir / n).unlink()
