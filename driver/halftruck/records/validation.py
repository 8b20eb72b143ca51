"""The record of a validation (FMU against the independent reference) and the tolerances its
verdicts use: the one home of those tolerances, for the comparison and its report."""

from __future__ import annotations

from dataclasses import dataclass, field

#: Displacement: max |FMU - reference| over the run, relative to the reference's peak |y_s|.
DISPLACEMENT_TOL = 1e-3
#: Relative tolerance per index. Integral indices are integrated by both sides; peak indices
#: are sampled on the FMU's internal 1 ms grid against the reference's 0.1 ms grid.
INDEX_TOL = {"road_damage": 1e-3, "ride_rms": 1e-3, "vdv": 1e-3,
             "crest_factor": 2e-3, "max_defl_f": 2e-3, "max_defl_r": 2e-3,
             "ride_rms_w": 1e-3, "vdv_w": 1e-3, "mtvv": 2e-3, "crest_factor_w": 2e-3,
             "dlc_f": 1e-3, "dlc_r": 1e-3, "road_stress_f": 1e-3, "road_stress_r": 1e-3,
             "travel_rms_f": 1e-3, "travel_rms_r": 1e-3,
             "damper_force_rms_f": 1e-3, "damper_force_rms_r": 1e-3,
             # A lift-off's start and end fall inside the FMU's 1-ms steps: its airborne time
             # converges as O(h^2) (1.6 % at 1 ms, 0.2 % at 0.5 ms on the class E case).
             "liftoff_f": 3e-2, "liftoff_r": 3e-2}
#: Indices compared by their excess over 1 (a factor of 1.004 agreeing to 1e-3 says nothing).
EXCESS_INDICES = ("road_stress_f", "road_stress_r")
COMMUNICATION_STEP = 1e-3


#: Figures compared in a spectral case (the standard deviations a simulation estimates).
SPECTRAL_FIGURES = ("dlc_f", "dlc_r", "ride_rms", "ride_rms_w", "travel_rms_f", "travel_rms_r")
#: A spectral case passes within this many standard errors of one Gaussian realisation.
SPECTRAL_SIGMAS = 4.0
#: The band [Hz] over which a simulated PSD's mean ratio to the exact one is taken, and how
#: far from 1 it may be: thousands of Welch bins of about 40 degrees of freedom each make the
#: mean ratio of a correct simulation 1 within about 1 %.
PSD_BAND = (0.3, 30.0)
PSD_TOL = 0.05



@dataclass
class ValidationResult:
    """Every case's metrics and runs.

    Attributes
    ----------
    fmu_name : str
        File name of the FMU validated.
    cases : list of tuple
        ``(case, CaseMetrics, fmu run, reference run)`` per FMU-vs-reference case.
    spectral : list of tuple
        ``(case, CaseMetrics, fmu run, exact SpectralFigures, psd)`` per spectral case,
        ``psd`` signal -> ``(f [Hz], Welch estimate, exact PSD)``.
    pooled : list of tuple
        ``(case, CaseMetrics, pooled summary, exact SpectralFigures, RecordPlan)`` per pooled
        case.
    not_run : list of tuple
        ``(case name, reason)`` of each case that could not run here (an FMU it needs is
        missing); the validation passes only when every case ran and passed.
    stiffness : list of tuple
        ``(case, CaseMetrics, rows)`` per air-spring stiffness case, ``rows`` one dict per
        load, axle and limit (FMU, closed form, relative difference).
    """

    fmu_name: str
    cases: list = field(default_factory=list)
    spectral: list = field(default_factory=list)
    pooled: list = field(default_factory=list)
    not_run: list = field(default_factory=list)
    stiffness: list = field(default_factory=list)

    def _every(self) -> list:
        return [row[1] for row in self.cases + self.stiffness + self.spectral + self.pooled]

    @property
    def passed(self) -> bool:
        return not self.not_run and all(m.passed for m in self._every())

    def metrics(self) -> dict:
        """``metrics.json``: ``{"passed": bool, "cases": [...], "not_run": [...]}``."""
        return {"passed": self.passed, "cases": [m.to_dict() for m in self._every()],
                "not_run": [{"name": n, "reason": r} for n, r in self.not_run]}
