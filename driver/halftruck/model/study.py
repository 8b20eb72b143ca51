"""The published study's own numbers, as data: its s grid, tables, comparisons, initial set-ups.

Only the study's reported values live here (to be shown beside ours); nothing of our runs.
"""

from __future__ import annotations

from halftruck_phys.parameters import SUSPENSION_NAMES, TABLE3_LINEAR, TABLE4_NONLINEAR

#: The study's static-deflection grid [m].
STUDY_S = (0.05, 0.07, 0.09, 0.11, 0.13, 0.15, 0.17, 0.19, 0.21, 0.23)
#: The study's road-damage PI [10^13 N^4] per s in STUDY_S (Tables 5, 6, 9, 10).
STUDY_PI = {
    ("nonlinear", "sine"): (2.17, 2.72, 2.85, 2.29, 2.57, 2.34, 2.52, 2.35, 2.29, 1.76),
    ("linear", "sine"): (4.91, 6.68, 6.07, 4.97, 4.23, 4.94, 4.92, 5.02, 4.00, 6.09),
    ("nonlinear", "bump"): (1.97, 1.97, 1.93, 1.94, 1.93, 1.96, 1.88, 1.90, 1.89, 1.91),
    ("linear", "bump"): (2.18, 2.12, 2.10, 2.05, 2.08, 2.02, 2.23, 2.13, 2.19, 2.16),
}
STUDY_TABLE = {("nonlinear", "sine"): 5, ("linear", "sine"): 6, ("nonlinear", "bump"): 9,
               ("linear", "bump"): 10}
#: The study's comparisons: % less road damage, % better ride comfort.
STUDY_VS_INITIAL = {  # Tables 7 (sine) and 11 (bump)
    ("nonlinear", "sine"): (82.98, 1.96), ("linear", "sine"): (77.32, 15.67),
    ("nonlinear", "bump"): (18.96, 28.07), ("linear", "bump"): (13.67, 16.11),
}
STUDY_NL_VS_LIN = {"sine": (69.87, 3.59)}  # Table 8
#: The study's Table 5 design at s = 0.05 m (SI), which breaks its own static limit.
STUDY_TABLE5_S005 = {"k1": 361.08e3, "k2": 5.25e7, "k3": 198.56e3, "k4": 2.70e7}
#: The study's Table 6 front spring at some s [N/m], below its own eq. 14 bound of 100 kN/m.
STUDY_TABLE6_K_SF = 2.0e3


def initial_setup(suspension: str) -> dict:
    """The six suspension parameters of the study's initial set-up (Table 3 or 4) [SI]."""
    table = TABLE3_LINEAR if suspension == "linear" else TABLE4_NONLINEAR
    return {k: table[k] for k in SUSPENSION_NAMES}
