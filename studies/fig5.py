"""Fig. 5: horizontal and vertical ground reaction forces over the gait cycle, model mean ± SD
against Winter 1991, R in each panel.

Writes ``fig5.png`` (the representative participant: the first listed whose optimum walks),
``fig5_<participant>.png`` for every walking participant and ``fig5.txt`` (each
participant's strides, or why it has none).

    python -m studies.fig5 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies.common import Study, script_main
from studies.figcycle import build_cycle_figure

NAME = "fig5"
TITLE = "Fig. 5: ground reaction forces"


def build(study: Study, out: Path) -> list[Path]:
    from neuromech.figures import fig5_grf

    return build_cycle_figure(study, out, NAME, TITLE, lambda cd, path, title: fig5_grf(cd, path, title=title))


def main(argv=None) -> int:
    return script_main("python -m studies.fig5", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
