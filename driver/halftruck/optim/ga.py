"""The genetic algorithm (pygad) and its settings; the one home of the fitness convention.

* Genes are the design variables scaled to [0, 1] (the bounds span six decades, and mutation
  within [0, 1] then treats every variable alike).
* pygad maximises, so :func:`fitness` turns our ranking (feasible first, then road damage;
  infeasible by violation) into one number; parents are chosen by rank, so only that order
  matters.
* pygad's run is a deterministic function of its seed and the fitness values it is given, so a
  GA rebuilt with the same settings and fed the logged evaluations retraces the interrupted run
  exactly; no pygad internals need saving.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from halftruck.core.settings import SEED_RANGE_TEXT, check_settings, seed_ok, setting
from halftruck.records.design import Design


@dataclass
class GASettings:
    """GA settings; defaults from the study's Table 2 where it gives them.

    Each field's ``metadata["help"]`` is its command-line help (the CLI flags are generated
    from these fields, so the defaults live here only).

    Attributes
    ----------
    population : int
        Designs per generation (Table 2: 20).
    generations : int
        Maximum generations (Table 2: 100).
    elitism : int
        Best designs copied unchanged into the next generation (Table 2: elite count 2).
    crossover : float or None
        Probability that a selected parent takes part in crossover (Table 2's crossover
        fraction: 0.8 linear, 0.9 nonlinear, used when None).
    mutation : float or None
        Per-gene mutation probability of an offspring (None: 1 / number of design variables).
    parents : int or None
        Parents selected (by rank) for mating each generation (None: half the population).
    stall_generations : int
        Stop when the best objective improved by no more than ``tolerance`` (relative) over
        this many generations (MATLAB's MaxStallGenerations default, 50).
    tolerance : float
        Relative stall tolerance (Table 2: 1e-6).
    seed : int
        Seed of every random draw of the GA.
    refine : bool
        Run the local refinement after the GA.
    refine_evaluations : int
        Simulation budget of the refinement.
    operators : {"sbx", "uniform"}
        ``"sbx"``: simulated binary crossover and polynomial mutation (real-coded GA, numpy
        over the population: :mod:`halftruck.optim.operators`);
        ``"uniform"``: scattered crossover and mutation by uniform replacement (MATLAB-like).
    """

    population: int = setting(20, "designs per generation")
    generations: int = setting(100, "max generations")
    elitism: int = setting(2, "elite count")
    crossover: float | None = setting(None, "crossover probability (default 0.8 linear, "
                                       "0.9 nonlinear)")
    mutation: float | None = setting(None, "per-gene mutation probability (default 1 / "
                                      "number of design variables)")
    parents: int | None = setting(None, "parents selected by rank per generation (default: "
                                   "half the population)")
    stall_generations: int = setting(50, "stop when the best improved <= tolerance over this "
                                      "many generations")
    tolerance: float = setting(1e-6, "relative stall tolerance")
    seed: int = setting(1, "seed of the GA (same seed, same result)")
    refine: bool = setting(True, "skip the COBYLA refinement", flag="--no-refine")
    refine_evaluations: int = setting(150, "simulation budget of the refinement")
    operators: str = setting("sbx", "sbx: SBX crossover + polynomial mutation; uniform: "
                              "scattered crossover + uniform replacement (MATLAB-like)")

    def resolved(self, suspension: str, n_var: int) -> "GASettings":
        """These settings with every None default replaced by its value for the problem."""
        out = GASettings(**asdict(self))
        if out.crossover is None:
            out.crossover = 0.8 if suspension == "linear" else 0.9
        if out.parents is None:
            out.parents = max(2, out.population // 2)
        if out.mutation is None:
            out.mutation = 1.0 / n_var
        return out

    def check(self) -> None:
        """Raise ValueError naming the first setting of the wrong type or out of range."""
        check_settings(self, "GA setting", lambda: [
            ("population", 2 <= self.population <= 100_000, "in [2, 100000]"),
            ("generations", 1 <= self.generations <= 1_000_000, "in [1, 1000000]"),
            ("elitism", 0 <= self.elitism < self.population, "in [0, population)"),
            ("crossover", self.crossover is None or 0.0 <= self.crossover <= 1.0, "in [0, 1]"),
            ("mutation", self.mutation is None or 0.0 <= self.mutation <= 1.0, "in [0, 1]"),
            ("parents", self.parents is None or 2 <= self.parents <= self.population,
             "in [2, population]"),
            ("stall_generations", self.stall_generations >= 1, ">= 1"),
            ("tolerance", self.tolerance >= 0.0, "a finite number >= 0"),
            ("seed", seed_ok(self.seed), SEED_RANGE_TEXT),
            ("refine_evaluations", self.refine_evaluations >= 1, ">= 1"),
            ("operators", self.operators in OPERATORS, " or ".join(map(repr, OPERATORS))),
        ])


#: Distribution indices of SBX crossover and polynomial mutation.
SBX_ETA = 15
POLYNOMIAL_ETA = 20


def _sbx(settings: "GASettings") -> dict:
    # numpy over the population (halftruck.optim.operators): pygad's own per-gene SBX and
    # polynomial mutation cost ~0.5 s per 20 x 100 GA, as much as a thousand simulations.
    from halftruck.optim.operators import polynomial_mutation, sbx_crossover

    return dict(crossover_type=sbx_crossover(SBX_ETA, settings.crossover, settings.seed),
                mutation_type=polynomial_mutation(POLYNOMIAL_ETA, settings.mutation,
                                                  settings.seed),
                mutation_by_replacement=False)


#: The operator sets by name: each gives pygad's operator arguments for resolved settings.
OPERATORS = {
    "sbx": _sbx,
    "uniform": lambda settings: dict(crossover_type="scattered", mutation_type="random",
                                     mutation_by_replacement=True),
}

#: Fitness scale of the infeasible: below ``-INFEASIBLE_FLOOR``, far under minus any finite
#: road damage a run can produce, yet violations up to 1e9 stay finite and distinct.
INFEASIBLE_FLOOR = 1e250


def fitness(design: Design) -> float:
    """pygad's (maximised) fitness of a design, ordered exactly like :meth:`Design.rank_key`.

    Feasible: ``-road_damage`` itself, so designs stay distinguishable at any scale of the
    road damage (a ratio like ``1 / (1 + RD / 1e13)`` rounds to 1.0 once RD is below ~1e-3
    N^4 and the GA goes blind). Infeasible: ``-INFEASIBLE_FLOOR * (1 + violation)``.
    """
    if design.feasible:
        return -min(design.road_damage, INFEASIBLE_FLOOR)
    return -INFEASIBLE_FLOOR * (1.0 + design.violation)


def stalled(history: list, settings: GASettings) -> bool:
    """Whether the best road damage improved by <= ``tolerance`` (relative) over the last
    ``stall_generations`` generations."""
    return series_stalled(history, "best_road_damage", settings.stall_generations,
                          settings.tolerance, larger_is_better=False)


def series_stalled(history: list, key: str, n: int, tolerance: float, *,
                   larger_is_better: bool) -> bool:
    """The one stall rule: ``history[-1][key]`` improved on ``history[-1 - n][key]`` by no
    more than ``tolerance`` relative to the newer value (False while either is None)."""
    if len(history) <= n:
        return False
    old, new = history[-1 - n][key], history[-1][key]
    if old is None or new is None:
        return False
    gain = new - old if larger_is_better else old - new
    return gain <= tolerance * abs(new)


class GAAborted(BaseException):
    """Carries an exception out of pygad's callbacks: pygad logs every ``Exception`` raised in
    them with a traceback before re-raising it, and the CLI prints one line, not a traceback.
    ``error`` is the original exception."""

    def __init__(self, error: BaseException):
        super().__init__(str(error))
        self.error = error


def _carried(fn):
    def call(*args):
        try:
            return fn(*args)
        except Exception as exc:
            raise GAAborted(exc) from None
    return call


def make_ga(n_var: int, settings: GASettings, batch_fitness, on_generation):
    """A pygad GA over ``n_var`` genes in [0, 1].

    Parameters
    ----------
    n_var : int
    settings : GASettings
        Resolved (no None left).
    batch_fitness : callable
        ``(unit_designs (S, n_var)) -> list of S Design``; :func:`fitness` is applied here.
    on_generation : callable
        pygad's per-generation callback (return ``"stop"`` to end the run).

    An ``Exception`` in either callback leaves ``run()`` as :class:`GAAborted`.
    """
    import pygad

    @_carried
    def fitness_func(ga, solutions, indices):
        return [fitness(d) for d in batch_fitness(np.atleast_2d(solutions))]

    return pygad.GA(num_generations=settings.generations,
                    num_parents_mating=settings.parents,
                    fitness_func=fitness_func,
                    fitness_batch_size=settings.population,
                    sol_per_pop=settings.population, num_genes=n_var,
                    init_range_low=0.0, init_range_high=1.0,
                    gene_space=[{"low": 0.0, "high": 1.0}] * n_var,
                    # numpy.float64, not float: the same genes (tested), but pygad then skips a
                    # per-gene type conversion (a quarter of its time per generation).
                    gene_type=np.float64,
                    parent_selection_type="rank", keep_elitism=settings.elitism,
                    crossover_probability=settings.crossover,
                    mutation_probability=settings.mutation,
                    random_seed=settings.seed, suppress_warnings=True,
                    on_generation=_carried(on_generation),
                    **OPERATORS[settings.operators](settings))
