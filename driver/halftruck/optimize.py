"""Genetic-algorithm optimisation of a :class:`~halftruck.problem.SuspensionProblem` (pygad).

* Genes are the design variables scaled to [0, 1] (the bounds span six decades, and mutation by
  replacement within [0, 1] then treats every variable alike).
* Fitness follows :meth:`Evaluation.fitness` (feasible above infeasible, no penalty weight) and
  parents are chosen by rank, so only the order of designs matters.
* Each generation's new designs are evaluated in one batch through an executor; designs already
  seen (elites, repeats) are not simulated again.
* After every generation the whole GA state (population, both of pygad's random generators,
  history, evaluation cache) is written atomically to ``DIR/checkpoint.pkl``; re-running the same
  command continues from it and ends with exactly the uninterrupted result.
* An optional local refinement (COBYLA from the GA's best, like MATLAB ga's HybridFcn) is
  reported separately from the pure GA result.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cloudpickle
import numpy as np

from . import interrupt
from .problem import Evaluation, SuspensionProblem
from .records import jsonable, write_json

CHECKPOINT = "checkpoint.pkl"
RESULT = "result.json"


@dataclass
class GASettings:
    """GA settings; defaults from the study's Table 2 where it gives them.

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
        Per-gene mutation probability of an offspring (None: 1 / number of genes).
    parents : int or None
        Parents selected (by rank) for mating each generation (None: half the population).
    stall_generations : int
        Stop when the best objective improved by no more than ``tolerance`` (relative) over this
        many generations (MATLAB's MaxStallGenerations default, 50).
    tolerance : float
        Relative stall tolerance (Table 2: 1e-6).
    seed : int
        Seed of every random draw of the GA.
    refine : bool
        Run the local refinement after the GA.
    refine_evaluations : int
        Simulation budget of the refinement.
    operators : {"sbx", "uniform"}
        ``"sbx"``: simulated binary crossover and polynomial mutation (real-coded GA);
        ``"uniform"``: scattered crossover and mutation by uniform replacement (MATLAB-like).
    """

    population: int = 20
    generations: int = 100
    elitism: int = 2
    crossover: float | None = None
    mutation: float | None = None
    parents: int | None = None
    stall_generations: int = 50
    tolerance: float = 1e-6
    seed: int = 1
    refine: bool = True
    refine_evaluations: int = 150
    operators: str = "sbx"

    def resolved(self, suspension: str) -> "GASettings":
        out = GASettings(**asdict(self))
        if out.crossover is None:
            out.crossover = 0.8 if suspension == "linear" else 0.9
        if out.parents is None:
            out.parents = max(2, out.population // 2)
        if out.mutation is None:
            out.mutation = 1.0 / (4 if suspension == "linear" else 6)
        return out

    def check(self) -> None:
        """Raise ValueError naming the first setting out of range."""
        rules = [
            ("population", self.population >= 2, ">= 2"),
            ("generations", self.generations >= 1, ">= 1"),
            ("elitism", 0 <= self.elitism < self.population, "in [0, population)"),
            ("crossover", self.crossover is None or 0.0 <= self.crossover <= 1.0, "in [0, 1]"),
            ("mutation", self.mutation is None or 0.0 <= self.mutation <= 1.0, "in [0, 1]"),
            ("parents", self.parents is None or 2 <= self.parents <= self.population,
             "in [2, population]"),
            ("stall_generations", self.stall_generations >= 1, ">= 1"),
            ("tolerance", self.tolerance >= 0.0, ">= 0"),
            ("seed", 0 <= self.seed < 2**32, "in [0, 2^32)"),
            ("refine_evaluations", self.refine_evaluations >= 1, ">= 1"),
            ("operators", self.operators in ("sbx", "uniform"), "'sbx' or 'uniform'"),
        ]
        for name, ok, allowed in rules:
            if not ok:
                raise ValueError(f"GA setting {name} = {getattr(self, name)!r} must be {allowed}")


_OPERATORS = {
    "sbx": dict(crossover_type="sbx", sbx_crossover_eta=15, mutation_type="polynomial",
                polynomial_mutation_eta=20, mutation_by_replacement=False),
    "uniform": dict(crossover_type="scattered", mutation_type="random",
                    mutation_by_replacement=True),
}


class Evaluator:
    """Evaluates designs through an executor, simulating each distinct design once.

    Parameters
    ----------
    problem : SuspensionProblem
    executor : Executor
        Where the simulations run (see :mod:`halftruck.executors`).
    log : callable
        Receives one line per failed simulation.
    """

    def __init__(self, problem: SuspensionProblem, executor, log=None):
        self.problem = problem
        self.executor = executor
        self.cache: dict[bytes, Evaluation] = {}
        self.simulations = 0
        self.log = log or (lambda msg: None)

    @staticmethod
    def key(x) -> bytes:
        return np.asarray(x, dtype=np.float64).tobytes()

    def evaluate(self, xs) -> list[Evaluation]:
        """Evaluations of the designs ``xs`` (SI), in order."""
        interrupt.check()  # between batches is a safe point (no FMU call under way)
        xs = [np.asarray(x, dtype=float) for x in xs]
        todo = {}
        for x in xs:
            k = self.key(x)
            if k not in self.cache and k not in todo:
                todo[k] = x
        if todo:
            runs = [self.problem.to_params(x) for x in todo.values()]
            outcomes = self.executor.map_runs(runs, self.problem.duration)
            for (k, x), (indices, error) in zip(todo.items(), outcomes):
                ev = self.problem.evaluate_outcome(x, indices, error)
                if error:
                    self.log(f"simulation failed, design counted infeasible: {error}")
                self.cache[k] = ev
            self.simulations += len(todo)
        return [self.cache[self.key(x)] for x in xs]

    def __getstate__(self):  # the executor holds processes: never pickled
        state = dict(self.__dict__)
        state["executor"] = None
        state["log"] = None
        return state


class _Fitness:
    """pygad batch fitness callable; picklable for checkpoints (the evaluator is re-attached)."""

    def __init__(self, evaluator: Evaluator):
        self.evaluator = evaluator

    def __call__(self, ga, solutions, indices):
        problem = self.evaluator.problem
        xs = [problem.from_unit(np.clip(u, 0.0, 1.0)) for u in np.atleast_2d(solutions)]
        return [ev.fitness() for ev in self.evaluator.evaluate(xs)]

    def __getstate__(self):
        return {}

    def __setstate__(self, state):
        self.evaluator = None


class _Interrupted(BaseException):  # not Exception: pygad logs and re-raises those
    pass


def _identity(problem_desc: dict, settings: dict) -> str:
    """Canonical text of what defines a run: the problem and the resolved GA settings."""
    return json.dumps(jsonable({"problem": problem_desc, "settings": settings}), sort_keys=True)


def _fingerprint(problem: SuspensionProblem, settings: GASettings) -> str:
    resolved = asdict(settings.resolved(problem.suspension))
    return hashlib.sha256(_identity(problem.describe(), resolved).encode()).hexdigest()


def check_output_dir(out_dir: Path, problem: SuspensionProblem,
                     settings: GASettings) -> "OptimizationResult | None":
    """Refuse a folder that holds another run's checkpoint or result, before anything is written.

    Returns the finished result of this very run when ``out_dir`` has one, else None.

    Raises
    ------
    ValueError
        When the checkpoint or result is unreadable or belongs to a different problem or GA
        settings.
    """
    out_dir = Path(out_dir)
    ckpt = out_dir / CHECKPOINT
    if ckpt.exists():
        try:
            state = cloudpickle.loads(ckpt.read_bytes())
        except Exception:
            raise ValueError(f"{ckpt} is unreadable; remove it to start afresh") from None
        if state.get("fingerprint") != _fingerprint(problem, settings):
            raise ValueError(f"{ckpt} belongs to a different run (problem or GA settings "
                             f"differ); use another output folder")
    try:
        done = load_result(out_dir)
    except (ValueError, TypeError):
        raise ValueError(f"{out_dir / RESULT} is unreadable; use another output folder") from None
    if done is not None:
        want = _identity(problem.describe(), asdict(settings.resolved(problem.suspension)))
        if _identity(done.problem, done.settings) != want:
            raise ValueError(f"{out_dir / RESULT} holds a different run (problem or GA settings "
                             f"differ); use another output folder")
    return done


def _atomic_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class _Progress:
    """One updating terminal line per run when stderr is a TTY; silent otherwise."""

    def __init__(self, label: str, total: int, enabled: bool | None = None):
        self.label = label
        self.total = total
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.monotonic()
        self.start_gen = None

    def update(self, gen: int, best: Evaluation | None):
        if not self.enabled:
            return
        if self.start_gen is None:
            self.start_gen = gen - 1
        done = gen - self.start_gen
        rate = (time.monotonic() - self.t0) / max(done, 1)
        eta = rate * (self.total - gen)
        if best is not None and best.feasible:
            text = f"best {best.road_damage:.4e} N^4"
        elif best is not None:
            text = f"no feasible yet (violation {best.violation:.3g})"
        else:
            text = ""
        sys.stderr.write(f"\r{self.label}: gen {gen}/{self.total} {text}  ETA {eta:5.0f} s ")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


@dataclass
class OptimizationResult:
    """Outcome of one optimisation (``result.json``)."""

    suspension: str
    road: str
    s: float
    feasible: bool
    message: str
    params: dict | None
    road_damage: float | None
    ride_rms: float | None
    static_deflection: dict | None
    max_dynamic_deflection: dict | None
    seed: int
    generations_run: int
    evaluations: int
    history: list = field(default_factory=list)
    refined: dict | None = None
    min_static_deflection: dict | None = None
    settings: dict = field(default_factory=dict)
    problem: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

    def to_dict(self) -> dict:
        return jsonable(asdict(self))

    @classmethod
    def from_dict(cls, d: dict) -> "OptimizationResult":
        return cls(**{k: d.get(k) for k in cls.__dataclass_fields__ if k in d})

    def best_params(self) -> dict | None:
        """Refined parameters when the refinement was accepted, else the GA's."""
        if self.refined and self.refined.get("accepted"):
            return self.refined["params"]
        return self.params

    def best_road_damage(self) -> float | None:
        if self.refined and self.refined.get("accepted"):
            return self.refined["road_damage"]
        return self.road_damage


def _design_record(problem: SuspensionProblem, ev: Evaluation) -> dict:
    return {
        "params": problem.suspension_params(ev.x),
        "road_damage": ev.road_damage,
        "ride_rms": ev.indices.get("ride_rms"),
        "static_deflection": {"front": ev.static_deflection[0], "rear": ev.static_deflection[1]},
        "max_dynamic_deflection": {"front": ev.indices.get("max_defl_f"),
                                   "rear": ev.indices.get("max_defl_r")},
    }


def refine(problem: SuspensionProblem, evaluator: Evaluator, start: Evaluation,
           budget: int) -> dict:
    """COBYLA from ``start`` on the unit cube; the log of the road damage as objective.

    Returns a record with ``accepted`` (better and feasible), the design and the evaluations used.
    """
    from scipy.optimize import minimize

    used_before = evaluator.simulations
    names = list(problem.names)

    def ev_of(u):
        return evaluator.evaluate([problem.from_unit(np.clip(u, 0.0, 1.0))])[0]

    def objective(u):
        ev = ev_of(u)
        return math.log(ev.road_damage) if ev.road_damage > 0 else 100.0

    cons = [{"type": "ineq", "fun": (lambda u, c=c: -ev_of(u).constraints[c]
                                     if not math.isnan(ev_of(u).constraints[c]) else -1.0)}
            for c in ("static_front", "static_rear", "travel_front", "travel_rear")]
    u0 = problem.to_unit(start.x)
    res = minimize(objective, u0, method="COBYLA", constraints=cons,
                   bounds=[(0.0, 1.0)] * len(names),
                   options={"maxiter": budget, "rhobeg": 0.05, "tol": 1e-7})
    best = ev_of(res.x)
    # COBYLA may end marginally infeasible: then the best feasible point it visited counts.
    if not best.feasible:
        seen = [e for e in evaluator.cache.values() if e.feasible]
        best = min(seen, key=lambda e: e.rank_key())
    accepted = best.feasible and best.road_damage < start.road_damage
    record = _design_record(problem, best)
    record.update({"accepted": bool(accepted), "method": "COBYLA",
                   "evaluations": evaluator.simulations - used_before,
                   "improvement_pct": 100.0 * (start.road_damage - best.road_damage)
                   / start.road_damage})
    return record


def optimize(problem: SuspensionProblem, executor, settings: GASettings | None = None, *,
             out_dir: Path | None = None, log=None, progress: bool | None = None,
             stop_after: int | None = None) -> OptimizationResult:
    """Run the GA (and the refinement) on ``problem``; checkpoint into ``out_dir`` if given.

    Parameters
    ----------
    problem : SuspensionProblem
    executor : Executor
    settings : GASettings
    out_dir : Path, optional
        Folder for ``checkpoint.pkl``, ``result.json`` and ``convergence.png``. A checkpoint of
        the same problem and settings there is resumed; one of another run is an error.
    log : callable, optional
        Receives progress lines (start, end, failures).
    progress : bool, optional
        Show the terminal progress line (default: when stderr is a TTY).
    stop_after : int, optional
        Raise KeyboardInterrupt after this many generations of this call (for tests of resume).
    """
    import pygad

    log = log or (lambda msg: None)
    settings = (settings or GASettings()).resolved(problem.suspension)
    settings.check()
    t_start = time.monotonic()
    label = f"{problem.suspension}/{problem.road}/s={problem.s:g}"
    base = dict(suspension=problem.suspension, road=problem.road, s=problem.s,
                seed=settings.seed, settings=asdict(settings), problem=problem.describe())

    if not problem.statically_feasible_exists():
        d_f, d_r = problem.min_static_deflection()
        msg = (f"infeasible: the stiffest springs inside the bounds give static deflections "
               f"front {d_f:.4f} m, rear {d_r:.4f} m; s = {problem.s:g} m cannot be met")
        log(f"{label}: {msg}")
        result = OptimizationResult(feasible=False, message=msg, params=None, road_damage=None,
                                    ride_rms=None, static_deflection=None,
                                    max_dynamic_deflection=None, generations_run=0,
                                    evaluations=0, min_static_deflection={"front": d_f,
                                                                          "rear": d_r}, **base)
        _finish(result, out_dir)
        return result

    fingerprint = _fingerprint(problem, settings)
    ckpt_path = Path(out_dir) / CHECKPOINT if out_dir is not None else None
    state = None
    if ckpt_path is not None:
        check_output_dir(out_dir, problem, settings)
        if ckpt_path.exists():
            state = cloudpickle.loads(ckpt_path.read_bytes())

    if state is not None:
        evaluator: Evaluator = state["evaluator"]
        evaluator.executor = executor
        evaluator.log = log
        ga = state["ga"]
        history = state["history"]
        ga.fitness_func = _Fitness(evaluator)
        log(f"{label}: resuming after generation {ga.generations_completed}")
    else:
        evaluator = Evaluator(problem, executor, log)
        history = []
        ga = pygad.GA(num_generations=settings.generations,
                      num_parents_mating=settings.parents,
                      fitness_func=_Fitness(evaluator),
                      fitness_batch_size=settings.population,
                      sol_per_pop=settings.population, num_genes=problem.n_var,
                      init_range_low=0.0, init_range_high=1.0,
                      gene_space=[{"low": 0.0, "high": 1.0}] * problem.n_var,
                      gene_type=float,
                      parent_selection_type="rank", keep_elitism=settings.elitism,
                      crossover_probability=settings.crossover,
                      mutation_probability=settings.mutation,
                      random_seed=settings.seed, suppress_warnings=True,
                      **_OPERATORS[settings.operators])

    bar = _Progress(label, settings.generations, progress)
    done_this_call = [0]

    def best_of_population(g) -> Evaluation:
        xs = [problem.from_unit(np.clip(u, 0.0, 1.0)) for u in g.population]
        return min(evaluator.evaluate(xs), key=lambda e: e.rank_key())

    def on_generation(g):
        best = best_of_population(g)
        history.append({"generation": g.generations_completed,
                        "best_road_damage": best.road_damage if best.feasible else None,
                        "best_violation": best.violation,
                        "simulations": evaluator.simulations})
        bar.update(g.generations_completed, best)
        stalled = _stalled(history, settings)
        if ckpt_path is not None:
            g.on_generation = None  # the closure is rebuilt on resume
            blob = cloudpickle.dumps({"fingerprint": fingerprint, "ga": g, "history": history,
                                      "evaluator": evaluator})
            g.on_generation = on_generation
            _atomic_bytes(ckpt_path, blob)
        done_this_call[0] += 1
        if (stop_after is not None and done_this_call[0] >= stop_after) or interrupt.STOP.is_set():
            raise _Interrupted()
        if stalled:
            return "stop"
        return None

    ga.on_generation = on_generation
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    remaining = settings.generations - ga.generations_completed
    stalled_already = _stalled(history, settings)
    try:
        if remaining > 0 and not stalled_already:
            ga.num_generations = remaining
            ga.run()
    except _Interrupted:
        bar.close()
        raise KeyboardInterrupt from None
    finally:
        ga.on_generation = None
    bar.close()

    # The cache holds every design the GA evaluated, so its minimum is the best ever seen.
    best = min(evaluator.cache.values(), key=lambda e: e.rank_key())
    generations_run = ga.generations_completed
    if best.feasible:
        message = (f"feasible optimum after {generations_run} generations"
                   + (" (stalled)" if _stalled(history, settings) else ""))
    else:
        message = (f"no feasible design found in {generations_run} generations; the least "
                   f"violating design is reported (violation {best.violation:.3g})")
    rec = _design_record(problem, best)
    result = OptimizationResult(feasible=best.feasible, message=message,
                                params=rec["params"], road_damage=best.road_damage,
                                ride_rms=rec["ride_rms"],
                                static_deflection=rec["static_deflection"],
                                max_dynamic_deflection=rec["max_dynamic_deflection"],
                                generations_run=generations_run,
                                evaluations=evaluator.simulations, history=history, **base)
    log(f"{label}: {message}; road damage {best.road_damage:.5g} N^4, "
        f"{evaluator.simulations} simulations")
    interrupt.check()
    if settings.refine and best.feasible:
        result.refined = refine(problem, evaluator, best, settings.refine_evaluations)
        log(f"{label}: refined road damage {result.refined['road_damage']:.5g} N^4 "
            f"({result.refined['improvement_pct']:+.2f} %, {result.refined['evaluations']} "
            f"simulations{'' if result.refined['accepted'] else ', not accepted'})")
    result.wall_time_s = time.monotonic() - t_start
    _finish(result, out_dir)
    return result


def _stalled(history: list, settings: GASettings) -> bool:
    n = settings.stall_generations
    if len(history) <= n:
        return False
    old, new = history[-1 - n]["best_road_damage"], history[-1]["best_road_damage"]
    if old is None or new is None:
        return False
    return (old - new) <= settings.tolerance * abs(new)


def _finish(result: OptimizationResult, out_dir: Path | None) -> None:
    if out_dir is None:
        return
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / RESULT, result.to_dict())
    if result.history:
        from .plots import convergence_figure

        fig = convergence_figure(result.history, title=f"{result.suspension} suspension, "
                                 f"{result.road} road, s = {result.s:g} m")
        fig.savefig(out_dir / "convergence.png", dpi=110)
        import matplotlib.pyplot as plt

        plt.close(fig)
    ckpt = out_dir / CHECKPOINT
    if ckpt.exists():
        ckpt.unlink()


def load_result(out_dir: Path) -> OptimizationResult | None:
    """The finished result in ``out_dir``, or None."""
    path = Path(out_dir) / RESULT
    if not path.exists():
        return None
    return OptimizationResult.from_dict(json.loads(path.read_text()))
