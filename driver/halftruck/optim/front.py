"""Pure functions on objective vectors (all minimised): non-domination, hypervolume, knee,
trade-off figures. No simulation and no optimiser state here.

* **Normalisation** of the hypervolume: each scaled objective (see
  :mod:`halftruck.optim.objectives`) is mapped by ``(f - ideal) / (nadir - ideal)`` with ideal and
  nadir frozen once, from the feasible designs of the first generation that has any, so that the
  hypervolume of successive generations is one comparable series. The reference point is 1.1 in
  every normalised objective; points beyond it add nothing.
* **Knee**: after min-max normalising the front itself, the point farthest below the
  hyperplane through its extreme points (the ones minimising each objective): the design where
  giving up a little of any objective buys the least of the others (the "maximum distance from
  the convex hull of individual minima" knee of Das 1999, Branke et al. 2004). When the extreme
  points do not span a hyperplane, the point closest to the ideal point is taken instead.
"""

from __future__ import annotations

import numpy as np

#: Reference point of the hypervolume in normalised objectives.
HV_REFERENCE = 1.1


def non_dominated(points) -> np.ndarray:
    """Indices of the rows of ``points`` (n, m) that no other row dominates (sorted)."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    f = np.asarray(points, dtype=float)
    if len(f) == 0:
        return np.array([], dtype=int)
    return np.sort(NonDominatedSorting().do(f, only_non_dominated_front=True))


def dominates(a, b) -> bool:
    """Whether objective vector ``a`` dominates ``b`` (no worse in all, better in one)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(a <= b) and np.any(a < b))


def frozen_scale(points) -> tuple[list, list]:
    """``(ideal, nadir)`` of ``points`` for :func:`hypervolume`; an objective with no spread
    gets a span of 1 (a decade, for a log objective)."""
    f = np.asarray(points, dtype=float)
    ideal, nadir = f.min(axis=0), f.max(axis=0)
    nadir = np.where(nadir > ideal, nadir, ideal + 1.0)
    return ideal.tolist(), nadir.tolist()


def hypervolume(points, ideal, nadir) -> float:
    """Hypervolume of ``points`` (scaled objectives) normalised by ``ideal``/``nadir``, up to
    the reference point :data:`HV_REFERENCE` in every objective."""
    from pymoo.indicators.hv import HV

    f = np.asarray(points, dtype=float)
    if len(f) == 0:
        return 0.0
    ideal, nadir = np.asarray(ideal), np.asarray(nadir)
    z = (f - ideal) / (nadir - ideal)
    z = z[np.all(z < HV_REFERENCE, axis=1)]
    if len(z) == 0:
        return 0.0
    return float(HV(ref_point=np.full(f.shape[1], HV_REFERENCE))(z))


def knee_index(points) -> int:
    """Row of ``points`` (a non-dominated set, scaled objectives) that is the knee (see the
    module docstring)."""
    f = np.asarray(points, dtype=float)
    if len(f) <= 2:
        return 0
    lo, hi = f.min(axis=0), f.max(axis=0)
    z = (f - lo) / np.where(hi > lo, hi - lo, 1.0)
    extremes = z[np.argmin(f, axis=0)]  # row k minimises objective k
    try:
        normal = np.linalg.solve(extremes, np.ones(f.shape[1]))  # plane: normal . z = 1
    except np.linalg.LinAlgError:
        normal = None
    if normal is None or not np.all(np.isfinite(normal)) or np.linalg.norm(normal) == 0:
        return int(np.argmin(np.linalg.norm(z, axis=1)))
    below = (1.0 - z @ normal) / np.linalg.norm(normal)
    return int(np.argmax(below))


def best_within(values, budget_index: int, limit: float, target_index: int) -> int | None:
    """Row with the smallest objective ``target_index`` among rows whose objective
    ``budget_index`` is at most ``limit`` (None when there is none)."""
    v = np.asarray(values, dtype=float)
    ok = np.flatnonzero(v[:, budget_index] <= limit)
    if len(ok) == 0:
        return None
    return int(ok[np.argmin(v[ok, target_index])])


def epsilon_gap(point, front) -> float:
    """Multiplicative epsilon indicator of ``point`` against ``front`` (positive objectives):
    the smallest ``e`` such that some front row is at most ``(1 + e)`` times ``point`` in every
    objective. ``e <= 0``: the front has a row as good as the point or better."""
    p = np.asarray(point, dtype=float)
    f = np.asarray(front, dtype=float)
    return float(np.min(np.max(f / p - 1.0, axis=1)))
