"""Fig. 4: joint angles and torques over the gait cycle, model mean ± SD over strides against the
human mean ± SD, R in each panel.

Writes ``fig4.png`` (the representative participant: the first listed whose optimum walks),
``fig4_<participant>.png`` for every walking participant and ``fig4.txt`` (each
participant's strides, or why it has none).

    python -m studies.fig4 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies.common import Study, script_main
from studies.figcycle import build_cycle_figure

NAME = "fig4"
TITLE = "Fig. 4: joint angles and torques"


def build(study: Study, out: Path) -> list[Path]:
    from neuromech.figures import fig4_joints

    return build_cycle_figure(study, out, NAME, TITLE, lambda cd, path, title: fig4_joints(cd, path, title=title))


def main(argv=None) -> int:
    return script_main("python -m studies.fig4", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
