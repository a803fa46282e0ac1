"""Fig. 6: potential + kinetic, elastic and total mechanical energy over the gait cycle (mean ± SD
over strides).

Writes ``fig6.png`` (the representative participant: the first listed whose optimum walks),
``fig6_<participant>.png`` for every walking participant and ``fig6.txt`` (each
participant's strides, or why it has none).

    python -m studies.fig6 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies.common import Study, script_main
from studies.figcycle import build_cycle_figure

NAME = "fig6"
TITLE = "Fig. 6: mechanical energy"


def build(study: Study, out: Path) -> list[Path]:
    from neuromech.figures import fig6_energy

    return build_cycle_figure(study, out, NAME, TITLE, lambda cd, path, title: fig6_energy(cd, path, title=title))


def main(argv=None) -> int:
    return script_main("python -m studies.fig6", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
