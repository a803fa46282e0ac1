"""Fig. 4: joint angles and torques over the gait cycle, model mean ± SD over strides against the
human mean ± SD, R in each panel.

Writes ``fig4.png`` (the representative participant: the first listed whose optimum walks),
``fig4_<participant>.png`` for every walking participant and ``fig4.txt`` (each
participant's strides, or why it has none).

    python -m studies.fig4 --results results --out OUT
"""

from __future__ import annotations

from studies.figcycle import cycle_figure_script

NAME = "fig4"
TITLE = "Fig. 4: joint angles and torques"

build, main = cycle_figure_script(NAME, TITLE, "fig4_joints", __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
