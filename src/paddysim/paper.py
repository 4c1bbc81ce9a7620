"""The paper's facts, each in one home: Kameyama & Iizuka's trials per ridge height, their
stranding outcomes and Table 3.

Every table of outcomes is in one order, ``(stranded, trials)`` per height; the sweep's
``--preset paper``, the outcome tables, ``paddysim replicate`` and the calibration scripts
read them from here.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class PaperHeight:
    """One ridge height of the paper's tank experiment (sec. 2.1-2.2)."""

    height_mm: float  # mm, ridge height
    trials: int  # trials run at this height
    stranded: int | None  # trials in which the robot stranded; None: not reported


#: The paper's experiment, lowest ridge first (sec. 2.1: 3 trials at 0 mm, 5 at the others;
#: sec. 2.2: crossings succeed up to 40 mm; "it overcame 50 mm obstacles in two trials but
#: became stranded in three"; at 60 mm it strands; 55 mm is not reported).
PAPER_HEIGHTS: tuple[PaperHeight, ...] = (
    PaperHeight(height_mm=0.0, trials=3, stranded=0),
    PaperHeight(height_mm=30.0, trials=5, stranded=0),
    PaperHeight(height_mm=40.0, trials=5, stranded=0),
    PaperHeight(height_mm=50.0, trials=5, stranded=3),
    PaperHeight(height_mm=55.0, trials=5, stranded=None),
    PaperHeight(height_mm=60.0, trials=5, stranded=5),
)
#: Trials per ridge height, mm -> count (the sweep's ``--preset paper``).
PAPER_PRESET: dict[float, int] = {h.height_mm: h.trials for h in PAPER_HEIGHTS}
#: The paper's observations, ridge height in mm -> (stranded, trials), or None where the
#: paper reports nothing.
PAPER_OUTCOMES: dict[float, tuple[int, int] | None] = {
    h.height_mm: None if h.stranded is None else (h.stranded, h.trials) for h in PAPER_HEIGHTS
}
#: The paper's Table 3 (sec. 4.2): event -> (2-8 s band of a_x peaks, 0-1 s band of beta
#: changes).  "The 2-8 s components of a_x showed peaks when the behavior of the robot
#: changed ... the 0-1 s components of beta changed only at the time of collision."
PAPER_TABLE3: dict[str, tuple[bool, bool]] = {
    "motor start": (True, False),
    "collision": (True, True),
    "motor stop": (True, False),
}
