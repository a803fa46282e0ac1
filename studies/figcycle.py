"""Figs. 4-6 over the gait cycle, one file per walking participant plus the representative
participant's (the first listed whose optimum walks; the paper shows participant 1)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from neuromech.figures import strides_text
from studies.common import Study, cycles, placeholder_png, script_main


def build_cycle_figure(study: Study, out: Path, name: str, title: str, draw: Callable) -> list[Path]:
    """``draw(cycle_stats, path, title)`` for each walker with a gait cycle: ``<name>_<participant>.png``,
    and ``<name>.png`` for the first of them (a placeholder naming every reason when none)."""
    out = Path(out)
    paths, lines, first = [], [], None
    for e in study.entries():
        cd, why = cycles(e, study)
        if cd is None:
            lines.append(f"{e.name}: {why}")
            continue
        k = strides_text(cd["angle_hip"].cycles.shape[0])
        lines.append(f"{e.name}: {k} analysed")
        p = draw(cd, out / f"{name}_{e.name}.png", f"{title}, participant {e.name} ({k})")
        paths.append(p)
        if first is None:
            first = (e, cd, k)
    main_path = out / f"{name}.png"
    if first is None:
        paths.insert(0, placeholder_png(main_path, f"{title}: no participant's optimum walks", lines))
    else:
        e, cd, k = first
        paths.insert(0, draw(cd, main_path, f"{title}, participant {e.name} ({k}; representative)"))
    txt = out / f"{name}.txt"
    txt.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [*paths, txt]


def cycle_figure_script(name: str, title: str, figure: str, doc: str) -> tuple[
        Callable[[Study, Path], list[Path]], Callable[[Sequence[str] | None], int]]:
    """The entry points ``build(study, out)`` and ``main(argv)`` of the study script
    ``studies.<name>``: :func:`build_cycle_figure` drawing with ``neuromech.figures.<figure>``
    (imported when drawing), and its command line, described by the first line of ``doc``."""

    def build(study: Study, out: Path) -> list[Path]:
        from neuromech import figures

        draw = getattr(figures, figure)
        return build_cycle_figure(study, out, name, title, lambda cd, path, t: draw(cd, path, title=t))

    def main(argv: Sequence[str] | None = None) -> int:
        return script_main(f"python -m studies.{name}", doc.splitlines()[0], build, argv)

    return build, main
