"""Evaluating designs of a :class:`~halftruck.optim.problem.SuspensionProblem` through an executor.

:class:`Evaluator` simulates each distinct design once (elites and repeats come from its
cache) and keeps the log of every outcome in evaluation order, which is what a checkpoint
stores: replaying that log answers the same questions in the same order without simulating,
so a resumed optimiser retraces its steps exactly.

:class:`ScipyAdapter` is the one bridge to scipy's optimisers (the COBYLA refinement and
``verify``'s differential evolution): the log of the road damage as objective on the unit
cube, and the problem's constraints, by name, as ``c(u) <= 0``.
"""

from __future__ import annotations

import math

import numpy as np

from halftruck.core import interrupt
from halftruck.model.realizations import means, summarize
from halftruck.optim.problem import SuspensionProblem
from halftruck.records.design import Design
from halftruck.storage.run_folder import RunFolderError

#: Objective given to scipy for a failed or non-positive road damage (log scale): worse than
#: any real design (log(1e30 N^4) is 69).
FAILED_OBJECTIVE = 100.0


class Evaluator:
    """Evaluates designs through an executor, simulating each distinct design once.

    Parameters
    ----------
    problem : SuspensionProblem
    executor : Executor
        Where the simulations run (see :mod:`halftruck.execution.executors`).
    log : callable, optional
        Receives one line per failed simulation.
    replay : list of dict, optional
        Outcomes logged by an earlier evaluator of the same problem and model
        (:attr:`outcomes`): designs found there are answered from it, not simulated.
    """

    def __init__(self, problem: SuspensionProblem, executor, log=None, replay=None):
        self.problem = problem
        self.executor = executor
        self.cache: dict[bytes, Design] = {}
        self.outcomes: list[dict] = []
        #: Outcomes simulated by this evaluator (not replayed), in order: what a checkpoint
        #: written earlier lacks.
        self.fresh: list[dict] = []
        self.simulations = 0
        self.log = log or (lambda msg: None)
        self._replay = {self.key(o["x"]): o for o in (replay or [])}
        #: Designs answered from the replayed log, not simulated here (see :meth:`recheck`).
        self._replayed: set[bytes] = set()

    @staticmethod
    def key(x) -> bytes:
        return np.asarray(x, dtype=np.float64).tobytes()

    def evaluate(self, xs) -> list[Design]:
        """Designs of the variables ``xs`` (SI), in order."""
        xs = [np.asarray(x, dtype=float) for x in xs]
        todo = {}
        for x in xs:
            k = self.key(x)
            if k not in self.cache and k not in todo:
                todo[k] = x
        if todo:
            fresh = [k for k in todo if k not in self._replay]
            if fresh:
                interrupt.check()  # before a batch is a safe point (no FMU call under way)
                for k, (indices, error) in zip(fresh, self._simulate([todo[k] for k in fresh])):
                    self._replay[k] = {"x": [float(v) for v in todo[k]], "error": error,
                                       "indices": indices}
                    self.fresh.append(self._replay[k])
            for k, x in todo.items():
                outcome = self._replay.pop(k)
                design = self.problem.evaluate_outcome(x, outcome["indices"], outcome["error"])
                if design.error and k in fresh:
                    self.log(f"simulation failed, design counted infeasible: {design.error}")
                if k not in fresh:
                    self._replayed.add(k)
                self.cache[k] = design
                self.outcomes.append(outcome)
            self.simulations += len(todo)
        return [self.cache[self.key(x)] for x in xs]

    def _simulate(self, xs) -> list[tuple[dict | None, str]]:
        """``(indices or None, error)`` of each design of ``xs``, in one batch of every design's
        realisations; a design's indices are their means (one realisation on a deterministic
        road: its own indices)."""
        reasons = [self.problem.unrunnable(x) for x in xs]
        runs = [[] if why else self.problem.runs(x) for x, why in zip(xs, reasons)]
        outcomes = self.executor.map_runs([r for rs in runs for r in rs], self.problem.duration)
        out, start = [], 0
        for rs, why in zip(runs, reasons):
            if why:
                out.append((None, why))
                continue
            if len(rs) == 1 and not rs[0].get("twin"):  # its own indices are the means
                indices, error = outcomes[start]
                start += 1
                ok = indices is not None and not error
                out.append((indices, "") if ok else (None, error or "no result"))
                continue
            summary, error = summarize(outcomes[start:start + len(rs)], rs[0])
            start += len(rs)
            out.append((means(summary) if summary else None, error))
        return out

    def recheck(self, designs) -> None:
        """Simulate again those of ``designs`` answered from a replayed log, and compare.

        A checkpoint is data on disk: the answer of a resumed run must not rest on it
        unchecked. Runs are deterministic (same FMU, same parameters, same numbers on every
        host), so a logged outcome that its re-simulation does not reproduce was altered.

        Raises
        ------
        RunFolderError
            Naming the design and the index that differ.
        """
        todo = {self.key(d.x): d for d in designs if d is not None}
        todo = {k: d for k, d in todo.items() if k in self._replayed}
        if not todo:
            return
        for (k, d), (indices, error) in zip(todo.items(),
                                            self._simulate([d.x for d in todo.values()])):
            why = _mismatch(self.cache[k], indices, error)
            if why is not None:
                raise RunFolderError(f"the checkpoint's outcome of design {list(d.x)} is not "
                                     f"what simulating it gives ({why}): the checkpoint was "
                                     f"altered; remove it to start afresh")

    def log_for_checkpoint(self) -> list[dict]:
        """Every outcome known, in evaluation order (replayed ones not yet asked for last)."""
        return self.outcomes + list(self._replay.values())

    def best(self) -> Design:
        """Best design evaluated so far (Deb's rules)."""
        return min(self.cache.values(), key=lambda d: d.rank_key())


#: Relative difference allowed between a logged index and its re-simulation (runs are
#: bit-identical; this only absorbs a JSON round trip, which is exact for floats anyway).
RECHECK_RTOL = 1e-9


def _mismatch(logged: Design, indices: dict | None, error: str) -> str | None:
    if indices is None or logged.error:
        if bool(logged.error) != (indices is None):
            return (f"logged {'failed' if logged.error else 'successful'}, simulated "
                    f"{'failed: ' + error if indices is None else 'successful'}")
        return None
    for name, value in indices.items():
        was = logged.indices.get(name, math.nan)
        if not abs(was - value) <= RECHECK_RTOL * max(abs(value), 1e-300):
            return f"{name}: logged {was!r}, simulated {value!r}"
    return None


class ScipyAdapter:
    """A problem as scipy sees it: variables ``u`` in the unit cube, log objective, ``c <= 0``.

    Every method takes one point ``u`` of shape ``(n,)`` or, for vectorised callers such as
    ``differential_evolution(vectorized=True)``, a batch of shape ``(n, S)``; a batch costs
    one call to the executor.

    Parameters
    ----------
    evaluator : Evaluator
    objective : callable, optional
        ``Design -> float`` to minimise, finite for every design (default: log of the road
        damage, :data:`FAILED_OBJECTIVE` for a failed run).
    extra : dict, optional
        More constraints, name -> ``Design -> float`` (``<= 0`` when met), after the problem's
        own (e.g. the epsilon-constraint bounds of ``verify-front``).
    """

    def __init__(self, evaluator: Evaluator, objective=None, extra: dict | None = None):
        self.evaluator = evaluator
        self.problem = evaluator.problem
        self.n = evaluator.problem.n_var
        self.bounds = [(0.0, 1.0)] * self.n
        self._objective = objective or self._log_road_damage
        self.extra = dict(extra or {})
        self.constraint_names = tuple(self.problem.constraint_names) + tuple(self.extra)

    def designs(self, u) -> list[Design]:
        u = np.asarray(u, dtype=float)
        cols = u.reshape(self.n, -1).T  # (S, n)
        return self.evaluator.evaluate([self.problem.from_unit(np.clip(c, 0.0, 1.0))
                                        for c in cols])

    @staticmethod
    def _log_road_damage(d: Design) -> float:
        ok = not d.error and d.road_damage > 0.0
        return math.log(d.road_damage) if ok else FAILED_OBJECTIVE

    def _constraint(self, d: Design, name: str) -> float:
        value = self.extra[name](d) if name in self.extra else d.constraints[name]
        return value if math.isfinite(value) else 1.0  # a failed run violates every limit

    def objective(self, u):
        """The objective of ``u``: a float, or an array for a batch."""
        values = np.array([self._objective(d) for d in self.designs(u)])
        return float(values[0]) if np.ndim(u) == 1 else values

    def constraints(self, u):
        """The values of :attr:`constraint_names`, ``<= 0`` when met: shape ``(m,)`` for one
        point, ``(m, S)`` for a batch."""
        values = np.array([[self._constraint(d, c) for c in self.constraint_names]
                           for d in self.designs(u)]).T
        return values[:, 0] if np.ndim(u) == 1 else values

    def constraint(self, name: str):
        """The single constraint ``name`` as a callable of ``u`` (for COBYLA's dicts)."""
        return lambda u: self._constraint(self.designs(u)[0], name)

    def cobyla_constraints(self) -> list[dict]:
        """Every constraint as COBYLA's ``{"type": "ineq"}`` dicts (``fun(u) >= 0``)."""
        return [{"type": "ineq", "fun": (lambda u, f=self.constraint(c): -f(u))}
                for c in self.constraint_names]

    def met(self, d: Design) -> bool:
        """Feasible for the problem and every extra constraint."""
        return d.feasible and all(self._constraint(d, c) <= 0.0 for c in self.extra)
