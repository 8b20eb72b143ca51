"""The Annex II test inside the FMU (one doStep, the decay_* outputs) against the computation
it replaces: the FMU traced every 2 ms through fmpy, the trace low-passed by scipy's filtfilt,
its compression peaks found and the decrement fitted by numpy (the driver's code before the
analysis moved into the FMU, kept here as the independent check).

On the default sweep's 38 optima in preloaded mode (tests/data/annex_designs.json) and on the
study's Table 3 and Table 4 set-ups: every excitation, dampers fitted and removed.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from halftruck.standards import road_friendly as RF
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR, defaults

DESIGNS = json.loads((Path(__file__).parents[1] / "data" / "annex_designs.json").read_text())
#: The issue's bound; the two computations agree to ~1e-13 in practice.
AGREEMENT = 1e-6


def _compression_peaks(t, x):
    """Interior minima below 0 (and a release's start), one per compression: a minimum is a
    new peak only after the trace has been at or above 0 since the last peak and at least
    1 / 5 Hz after it; otherwise the deeper of the two is that compression's peak."""
    times, heights = [], []
    rebounded = False
    if len(x) > 1 and x[0] < 0 and x[1] >= x[0]:
        times.append(t[0])
        heights.append(-x[0])
    for i in range(1, len(x) - 1):
        if x[i] >= 0:
            rebounded = True
        elif x[i] < x[i - 1] and x[i] <= x[i + 1]:
            a, b, c = x[i - 1], x[i], x[i + 1]
            den = a - 2 * b + c
            shift = 0.5 * (a - c) / den if den != 0 else 0.0
            when, depth = t[i] + shift * (t[i + 1] - t[i]), -(b - 0.25 * (a - c) * shift)
            if times and (not rebounded or when - times[-1] < 1 / 5.0):
                if depth > heights[-1]:
                    times[-1], heights[-1] = when, depth
                rebounded = False
            elif not times or depth >= 0.01 * heights[0]:
                times.append(when)
                heights.append(depth)
                rebounded = False
    return np.array(times), np.array(heights)


def traced_test(runner, p, t0, t1, level):
    """(frequency [Hz], D, zeta, peaks) of one excitation, from its traced outputs."""
    run = runner.run({k: v for k, v in p.items() if not k.startswith("decay_")}, t1,
                     output_interval=RF.SAMPLE_INTERVAL, outputs=("y_s", "theta"))
    t = run.time
    above = run.series["y_s"] - p["a2"] * run.series["theta"] - level
    b, a = signal.butter(2, 5.0, fs=1.0 / (t[1] - t[0]))
    low = signal.filtfilt(b, a, above, padtype="even")
    window = t >= t0 - 1e-12
    pt, ph = _compression_peaks(t[window], low[window])
    if len(ph) < 2:
        return None, None, None, len(ph)  # not measured
    f = (len(pt) - 1) / (pt[-1] - pt[0])
    delta = -float(np.polyfit(np.arange(len(ph)), np.log(ph), 1)[0])
    return f, delta / (2 * math.pi), delta / math.sqrt(4 * math.pi ** 2 + delta ** 2), len(ph)


CASES = [(d["point"], d["suspension"]) for d in DESIGNS["designs"]] + [
    ("Table 3", TABLE3_LINEAR), ("Table 4", TABLE4_NONLINEAR)]


def test_the_data_holds_the_sweeps_38_designs():
    assert len(DESIGNS["designs"]) == 38
    assert all(d["point"].startswith("preloaded/") for d in DESIGNS["designs"])


@pytest.mark.parametrize("label,suspension", CASES, ids=[c[0] for c in CASES])
def test_the_fmus_decay_outputs_agree_with_the_traced_computation(runner, runner_executor,
                                                                  label, suspension):
    design = {**defaults(), **suspension}
    [result] = RF.road_friendly_tests(runner_executor, [design])
    made: dict = {}
    checked = 0
    for test in result.tests:
        base = dict(design)
        if test.dampers == "removed":
            base.update({"c_sf": 0.0, "c_sr": 0.0})
        p, t0, t1, level = RF._test_setup(base, test.method, made)
        f, d, zeta, peaks = traced_test(runner, p, t0, t1, level)
        where = f"{label} {test.method} dampers {test.dampers}"
        assert test.peaks == peaks, where
        if f is None:
            assert test.frequency_hz is None and test.damping_annex is None, where
            assert not test.measured, where
        else:
            assert test.frequency_hz == pytest.approx(f, rel=AGREEMENT), where
            assert test.damping_annex == pytest.approx(d, rel=AGREEMENT), where
            assert test.damping_ratio == pytest.approx(zeta, rel=AGREEMENT), where
        checked += 1
    assert checked == 6
