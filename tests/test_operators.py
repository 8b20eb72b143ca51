"""The vectorised SBX crossover and polynomial mutation draw from the same distributions as
pygad's per-gene operators (same distribution indices, bounds and probabilities)."""

import numpy as np
import pygad
import pytest
from scipy import stats

from halftruck.optim.ga import POLYNOMIAL_ETA, SBX_ETA
from halftruck.optim.operators import mate, polynomial_mutation, sbx_children

N = 20000
#: Two-sample Kolmogorov-Smirnov bound at alpha = 0.001 for N and N samples.
KS_BOUND = 1.95 * np.sqrt(2.0 / N)
PARENTS = np.array([[0.20, 0.50, 0.98, 0.30, 0.001],
                    [0.35, 0.52, 0.90, 0.30, 0.6]])


def _pygad(**kwargs):
    genes = PARENTS.shape[1]
    return pygad.GA(num_generations=1, num_parents_mating=2, fitness_func=lambda *a: 0.0,
                    sol_per_pop=4, num_genes=genes, gene_space=[{"low": 0.0, "high": 1.0}] * genes,
                    gene_type=np.float64, random_seed=3, suppress_warnings=True, **kwargs)


def test_sbx_children_have_pygads_distribution_gene_by_gene():
    ga = _pygad(crossover_type="sbx", sbx_crossover_eta=SBX_ETA, crossover_probability=None)
    # Without a crossover probability pygad mates rows k and k + 1: alternately (0, 1), (1, 0).
    theirs = ga.sbx_crossover(PARENTS, (N, PARENTS.shape[1]))
    order = np.arange(N) % 2
    ours = sbx_children(PARENTS[order], PARENTS[1 - order], SBX_ETA, np.random.default_rng(5))
    for g in range(PARENTS.shape[1]):
        if PARENTS[0, g] == PARENTS[1, g]:  # equal genes are copied, by both
            assert np.all(ours[:, g] == PARENTS[0, g]) and np.all(theirs[:, g] == PARENTS[0, g])
            continue
        assert stats.ks_2samp(ours[:, g], theirs[:, g]).statistic < KS_BOUND, g
    assert ours.min() >= 0.0 and ours.max() <= 1.0
    # Unbounded SBX is symmetric about the parents' mean; far from the bounds it stays so.
    assert ours[:, 1].mean() == pytest.approx(PARENTS[:, 1].mean(), abs=1e-3)


def test_polynomial_mutation_has_pygads_distribution_gene_by_gene():
    ga = _pygad(mutation_type="polynomial", polynomial_mutation_eta=POLYNOMIAL_ETA,
                mutation_probability=1.0)
    start = np.repeat(PARENTS[:1], N, axis=0)
    theirs = ga.polynomial_mutation(start.copy())
    ours = polynomial_mutation(POLYNOMIAL_ETA, 1.0, seed=9)(start.copy(), None)
    for g in range(PARENTS.shape[1]):
        assert stats.ks_2samp(ours[:, g], theirs[:, g]).statistic < KS_BOUND, g
    assert ours.min() >= 0.0 and ours.max() <= 1.0


def test_mutation_changes_each_gene_with_its_probability():
    start = np.full((N, 5), 0.5)
    out = polynomial_mutation(POLYNOMIAL_ETA, 0.2, seed=1)(start, None)
    changed = (out != 0.5).mean()
    assert changed == pytest.approx(0.2, abs=4 * np.sqrt(0.2 * 0.8 / out.size))


def test_mating_follows_the_crossover_probability():
    parents = np.arange(10.0)[:, None] * np.ones((1, 3))
    rng = np.random.default_rng(0)
    p1, p2, copy = mate(parents, 7, 0.0, rng)  # nobody mates: offspring k is parent k mod P
    assert copy.all() and np.array_equal(p1[:, 0], np.arange(7.0))
    p1, p2, copy = mate(parents, 5000, 1.0, rng)  # everybody does: two distinct parents
    assert not copy.any() and np.all(p1[:, 0] != p2[:, 0])
    # Every ordered pair equally likely: each parent is the first one a tenth of the time.
    counts = np.bincount(p1[:, 0].astype(int), minlength=10) / 5000
    assert counts == pytest.approx(np.full(10, 0.1), abs=0.02)


def test_the_same_seed_gives_the_same_ga():
    from halftruck.optim.ga import GASettings, make_ga
    from halftruck.records.design import Design

    def batch(units):
        return [Design(x=list(u), params={}, road_damage=float(np.sum((u - 0.3) ** 2)) + 1.0)
                for u in units]

    runs = []
    for _ in range(2):
        ga = make_ga(4, GASettings(generations=15).resolved("linear", 4), batch,
                     lambda ga: None)
        ga.run()
        runs.append(ga.population.copy())
    assert np.array_equal(runs[0], runs[1])
