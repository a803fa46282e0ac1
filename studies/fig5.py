"""Fig. 5: horizontal and vertical ground reaction forces over the gait cycle, model mean ± SD
against Winter 1991, R in each panel.

Writes ``fig5.png`` (the representative participant: the first listed whose optimum walks),
``fig5_<participant>.png`` for every walking participant and ``fig5.txt`` (each
participant's strides, or why it has none).

    python -m studies.fig5 --results results --out OUT
"""

from __future__ import annotations

from studies.figcycle import cycle_figure_script

NAME = "fig5"
TITLE = "Fig. 5: ground reaction forces"

build, main = cycle_figure_script(NAME, TITLE, "fig5_grf", __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
