"""NSGA-II / NSGA-III (pymoo) as the front's algorithm: its settings, how it is built and when
it has stalled. The checkpointed run that drives it is :mod:`halftruck.studies.pareto`."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from halftruck.core.settings import SEED_RANGE_TEXT, check_settings, seed_ok, setting
from halftruck.optim.ga import series_stalled

ALGORITHMS = ("auto", "nsga2", "nsga3")


@dataclass
class ParetoSettings:
    """Settings of the multi-objective search (each field's ``metadata["help"]`` is its
    command-line help; the defaults live here only).

    Attributes
    ----------
    population : int
        Designs per generation.
    generations : int
        Most generations.
    algorithm : {"auto", "nsga2", "nsga3"}
        ``auto``: NSGA-II for 2 objectives, NSGA-III for 3.
    stall_generations : int
        Stop when the front's hypervolume grew by no more than ``tolerance`` (relative) over
        this many generations.
    tolerance : float
    seed : int
    crossover_eta, mutation_eta : float
        Distribution indices of SBX crossover (probability 0.9) and polynomial mutation
        (pymoo's defaults).
    """

    population: int = setting(64, "designs per generation")
    generations: int = setting(200, "max generations")
    algorithm: str = setting("auto", "nsga2, nsga3, or auto (NSGA-II for 2 objectives, "
                              "NSGA-III for 3)")
    stall_generations: int = setting(25, "stop when the hypervolume grew <= tolerance over "
                                      "this many generations")
    tolerance: float = setting(1e-4, "relative hypervolume stall tolerance")
    seed: int = setting(1, "seed of the search (same seed, same front)")
    crossover_eta: float = setting(15.0, "SBX distribution index")
    mutation_eta: float = setting(20.0, "polynomial mutation distribution index")

    def check(self) -> None:
        """Raise ValueError naming the first setting of the wrong type or out of range."""
        check_settings(self, "front setting", lambda: [
            ("population", 4 <= self.population <= 100_000, "in [4, 100000]"),
            ("generations", 1 <= self.generations <= 100_000, "in [1, 100000]"),
            ("algorithm", self.algorithm in ALGORITHMS, " or ".join(ALGORITHMS)),
            ("stall_generations", self.stall_generations >= 1, ">= 1"),
            ("tolerance", self.tolerance >= 0.0, ">= 0"),
            ("seed", seed_ok(self.seed), SEED_RANGE_TEXT),
            ("crossover_eta", self.crossover_eta > 0, "> 0"),
            ("mutation_eta", self.mutation_eta > 0, "> 0"),
        ])

    def resolved(self, n_obj: int) -> "ParetoSettings":
        out = ParetoSettings(**asdict(self))
        if out.algorithm == "auto":
            out.algorithm = "nsga2" if n_obj == 2 else "nsga3"
        return out


def hv_stalled(history: list, settings: ParetoSettings) -> bool:
    """Whether the hypervolume grew by <= ``tolerance`` (relative) over the last
    ``stall_generations`` generations."""
    return series_stalled(history, "hypervolume", settings.stall_generations,
                          settings.tolerance, larger_is_better=True)


def algorithm(settings: ParetoSettings, n_obj: int):
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM
    from pymoo.operators.sampling.rnd import FloatRandomSampling

    common = dict(pop_size=settings.population, sampling=FloatRandomSampling(),
                  crossover=SBX(prob=0.9, eta=settings.crossover_eta),
                  mutation=PM(eta=settings.mutation_eta), eliminate_duplicates=True)
    if settings.algorithm == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(**common)
    from pymoo.algorithms.moo.nsga3 import NSGA3
    from pymoo.util.ref_dirs import get_reference_directions

    return NSGA3(ref_dirs=get_reference_directions("das-dennis", n_obj, n_partitions=
                                                   reference_partitions(settings.population,
                                                                        n_obj)), **common)


def reference_partitions(population: int, n_obj: int) -> int:
    """Most Das-Dennis partitions p whose C(p + m - 1, m - 1) reference directions do not
    outnumber the population (at least 1)."""
    p = 1
    while math.comb(p + 1 + n_obj - 1, n_obj - 1) <= population:
        p += 1
    return p
