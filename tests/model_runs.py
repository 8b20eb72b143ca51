"""Runs of the shipped physics model without FMI, for the fast tier."""

import numpy as np

from halftruck_phys import HalfTruckModel


def run_model(params, t_end, steps=None):
    """A :class:`HalfTruckModel` advanced to ``t_end`` [s] in one call or ``steps`` equal ones."""
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, t_end)
    if steps is None:
        m.advance(t_end)
    else:
        for t in np.linspace(0.0, t_end, steps + 1)[1:]:
            m.advance(float(t))
    return m


def outputs_of(params, t_end=2.0):
    """Every output of a run of ``params`` to ``t_end`` [s]."""
    return run_model(params, t_end).outputs()


def sampled(params, t_end, dt):
    """The final outputs and ``(t, signals)`` sampled every ``dt`` [s] (t > 0)."""
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, t_end)
    t = np.arange(1, int(round(t_end / dt)) + 1) * dt
    rows = []
    for ti in t:
        m.advance(float(ti))
        rows.append(m.signals())
    return m.outputs(), (t, {k: np.array([r[k] for r in rows]) for k in rows[0]})
