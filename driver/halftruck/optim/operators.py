"""Simulated binary crossover and polynomial mutation over the whole population at once.

The real-coded GA's operators (Deb & Agrawal 1995; Deb & Goyal 1996), in the bounded form pygad
3.9 implements per gene (``sbx_crossover``, ``polynomial_mutation``), written as numpy over the
offspring matrix and handed to pygad as its user-defined operators: the same distributions, the
same distribution indices and probabilities, only the random numbers are drawn in blocks (one
call per operator and generation instead of several per gene), so a run differs from pygad's
built-in one only through the random stream. Genes live in ``[0, 1]`` (:mod:`halftruck.optim.ga`).

Each operator draws from its own :class:`numpy.random.Generator`, seeded from the GA's seed, so a
GA rebuilt with the same settings retraces its run exactly (resume from a checkpoint).
"""

from __future__ import annotations

import numpy as np

#: Genes closer than this count as equal (pygad's ``near_zero``): the child copies them.
NEAR_ZERO = 1e-14
LOWER, UPPER = 0.0, 1.0


def sbx_children(p1: np.ndarray, p2: np.ndarray, eta: float, rng: np.random.Generator
                 ) -> np.ndarray:
    """One child per row of two parent matrices by bounded SBX with distribution index ``eta``.

    Per gene, with ``y1 <= y2`` the parents' values: ``beta = 1 + 2 min(y1 - lower,
    upper - y2) / (y2 - y1)``, ``alpha = 2 - beta^-(eta + 1)``, a uniform ``u`` gives the spread
    ``beta_q = (u alpha)^(1/(eta+1))`` for ``u <= 1/alpha``, else
    ``(1 / (2 - u alpha))^(1/(eta+1))``, and the child is one of ``(y1 + y2 -+ beta_q (y2 - y1)) / 2`` with equal chance, clipped to
    the bounds. Equal genes are copied from ``p1``.
    """
    y1 = np.clip(np.minimum(p1, p2), LOWER, UPPER)
    y2 = np.clip(np.maximum(p1, p2), LOWER, UPPER)
    span = y2 - y1
    same = span < NEAR_ZERO
    safe = np.where(same, 1.0, span)
    beta = 1.0 + 2.0 * np.minimum(y1 - LOWER, UPPER - y2) / safe
    alpha = 2.0 - beta ** -(eta + 1.0)
    u = rng.random(p1.shape)
    inner = u <= 1.0 / alpha
    # Each branch's base is positive only where it is used; the other is set to 1 (no NaN).
    base = np.where(inner, u * alpha, 1.0 / np.where(inner, 1.0, 2.0 - u * alpha))
    beta_q = base ** (1.0 / (eta + 1.0))
    sign = np.where(rng.random(p1.shape) < 0.5, -1.0, 1.0)
    child = np.clip(0.5 * ((y1 + y2) + sign * beta_q * span), LOWER, UPPER)
    return np.where(same, np.clip(p1, LOWER, UPPER), child)


def mate(parents: np.ndarray, n_offspring: int, probability: float,
         rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Choose each offspring's two parents as pygad's SBX does: every parent takes part with
    ``probability``; two distinct ones are drawn from those that do (one: it mates with
    itself; none: offspring ``k`` is parent ``k mod P`` unchanged). Returns the first and
    second parents' rows and the mask of offspring that are plain copies."""
    n_parents = len(parents)
    keys = rng.random((n_offspring, n_parents))
    taking = rng.random((n_offspring, n_parents)) < probability
    # Random keys among the taking parents: the two smallest are a uniform draw of two.
    order = np.argsort(np.where(taking, keys, np.inf), axis=1)
    count = taking.sum(axis=1)
    first = order[:, 0]
    second = np.where(count >= 2, order[:, 1 % n_parents], first)
    copy = count == 0
    own = np.arange(n_offspring) % n_parents
    first = np.where(copy, own, first)
    second = np.where(copy, own, second)
    return parents[first], parents[second], copy


def sbx_crossover(eta: float, probability: float, seed: int):
    """pygad's user-defined crossover ``(parents, offspring_size, ga) -> offspring``: SBX with
    distribution index ``eta``, each parent mating with ``probability``."""
    rng = np.random.default_rng([seed, 1])

    def crossover(parents, offspring_size, ga_instance):
        parents = np.asarray(parents, dtype=float)
        p1, p2, copy = mate(parents, offspring_size[0], probability, rng)
        children = sbx_children(p1, p2, eta, rng)
        return np.where(copy[:, None], p1, children)

    return crossover


def polynomial_mutation(eta: float, probability: float, seed: int):
    """pygad's user-defined mutation ``(offspring, ga) -> offspring``: each gene mutated with
    ``probability`` by the bounded polynomial mutation of distribution index ``eta``.

    With ``d_l = (v - lower) / (upper - lower)``, ``d_u = (upper - v) / (upper - lower)`` and a
    uniform ``q``: ``q <= 0.5`` moves down by ``(2q + (1 - 2q)(1 - d_l)^(eta+1))^(1/(eta+1)) - 1``,
    else up by ``1 - (2(1 - q) + 2(q - 0.5)(1 - d_u)^(eta+1))^(1/(eta+1))`` (times the range),
    clipped to the bounds.
    """
    rng = np.random.default_rng([seed, 2])
    e1 = eta + 1.0

    def mutation(offspring, ga_instance):
        v = np.clip(np.asarray(offspring, dtype=float), LOWER, UPPER)
        chosen = rng.random(v.shape) < probability
        q = rng.random(v.shape)
        width = UPPER - LOWER
        d_lower = (v - LOWER) / width
        d_upper = (UPPER - v) / width
        down = (2.0 * q + (1.0 - 2.0 * q) * (1.0 - d_lower) ** e1) ** (1.0 / e1) - 1.0
        up = 1.0 - (2.0 * (1.0 - q) + 2.0 * (q - 0.5) * (1.0 - d_upper) ** e1) ** (1.0 / e1)
        change = np.where(q <= 0.5, down, up)
        mutated = np.clip(v + change * width, LOWER, UPPER)
        return np.where(chosen, mutated, np.asarray(offspring, dtype=float))

    return mutation
