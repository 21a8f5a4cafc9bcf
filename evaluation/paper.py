"""The PACE paper's HCM table (Kocabas et al., 3DV 2024: "State-of-the-art comparison and ablation studies
on the HCM dataset"), in the evaluator's units (mm; ACCEL and CAM ACCEL in mm/frame²), for the benchmarks
that set their targets against it (benchmarks/pace.py, benchmarks/calibrate_perception.py).

Its "Initialization" row differs from its "HybrIK + SLAM" row on four columns although both are the
detector and the SLAM as they are; the perception is calibrated on the latter (docs/perception.md).
"""

from __future__ import annotations

from evaluation.metrics import PAPER_METRICS

COLUMNS: tuple[str, ...] = PAPER_METRICS
#: Row name → the eight figures in :data:`COLUMNS` order.
HCM_TABLE: dict[str, tuple[float, ...]] = {
    "initialisation": (1116.3, 650.0, 1083.1, 67.6, 54.3, 155.8, 1670.7, 17.1),
    "stage1": (1116.3, 650.0, 1083.1, 67.6, 54.3, 155.8, 643.0, 17.1),
    "stage2": (937.0, 488.2, 901.9, 67.6, 54.6, 155.8, 504.9, 18.1),
    "stage3": (904.5, 478.2, 877.9, 66.6, 17.6, 155.8, 501.3, 17.3),
    "stage4_no_pcl": (870.1, 487.4, 844.1, 67.6, 53.2, 166.4, 505.0, 15.4),
    "stages_2-4": (978.6, 566.2, 939.7, 89.9, 16.1, 164.0, 550.6, 19.7),
    "stages_3-4": (953.2, 490.0, 923.7, 68.8, 18.4, 160.1, 523.2, 17.1),
    "direct": (1137.3, 780.3, 1100.9, 67.6, 51.3, 155.8, 1670.7, 17.1),
    "glamr": (1977.6, 653.8, 1958.0, 86.0, 33.4, 1295.2, 1714.6, 282.9),
    "slahmr": (888.9, 483.5, 862.2, 69.9, 14.9, 155.8, 506.5, 17.6),
    "stage4": (861.2, 478.3, 839.5, 65.3, 16.7, 137.5, 459.7, 16.2),
}
#: The paper's name of each row.
LABELS: dict[str, str] = {
    "initialisation": "Initialisation", "direct": "HybrIK + SLAM (direct)",
    "stage1": "Stage-1 (cam. traj. transform)", "stage2": "Stage-2 (+ global human orientation)",
    "stage3": "Stage-3 (+ local body pose)", "stage4_no_pcl": "Stage-4 w/o E_PCL",
    "stages_2-4": "Stages 2-4 at once", "stages_3-4": "Stages 3-4 at once", "glamr": "GLAMR",
    "slahmr": "SLAHMR", "stage4": "Stage-4 (PACE)",
}


def paper_row(name: str) -> dict[str, float]:
    """One row of the table as ``{column: figure}``."""
    return dict(zip(COLUMNS, HCM_TABLE[name]))


#: The row of the paper's table each bundled method's board row stands beside (``hcm-leaderboard``).
_METHOD_ROWS: dict[str, str] = {"direct": "direct", "glamr": "glamr", "slahmr": "slahmr", "pace": "stage4"}
#: PACE's stage and ablation rows (the variant folders of ``hcm-baseline pace --stages 1,2,3,4 --variants``).
_PACE_ROWS = ("stage1", "stage2", "stage3", "stage4", "stage4_no_pcl", "stages_2-4", "stages_3-4")
SOURCE = 'PACE (Kocabas et al., 3DV 2024), "State-of-the-art comparison and ablation studies on the HCM dataset"'


def row_for(method: str, stage: str | None = None) -> str | None:
    """The key of :data:`HCM_TABLE` a board row of ``method`` (and ``stage``, a variant folder such as
    ``stage1``) corresponds to, or None. ``method`` is a bundled method's name, or begins with one and a
    space (``pace (100 steps a stage)``, as ``make demo`` labels its rows). ``pace`` with no stage or
    ``stage4`` is the paper's PACE row,
    ``pace`` with ``stage1`` … ``stages_3-4`` its ablation rows; ``direct``, ``glamr`` and ``slahmr``
    their rows (stages of those have none)."""
    words = method.strip().lower().split()
    key = _METHOD_ROWS.get(words[0]) if words else None
    if key is None:
        return None
    if not stage:
        return key
    if key == "stage4" and stage in _PACE_ROWS:
        return stage
    return None
