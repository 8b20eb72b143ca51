"""ISO 2631-1 whole-body vibration: the Wk frequency weighting and its indices.

The weighting is the band-limited Wk of ISO 2631-1:1997 Annex A as parameterised in ISO 8041
(Table of weighting parameters), the product of four second-order sections in ``s = j 2 pi f``::

    high pass       H_h = s^2 / (s^2 + w1 s / Q1 + w1^2)             f1 = 0.4 Hz,  Q1 = 1/sqrt 2
    low pass        H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2)            f2 = 100 Hz,  Q2 = 1/sqrt 2
    a-v transition  H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)
                                                         f3 = f4 = 12.5 Hz, Q4 = 0.63
    upward step     H_s = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)
                                                         f5 = 2.37 Hz, Q5 = 0.91,
                                                         f6 = 3.35 Hz, Q6 = 0.91

with gain K = 1. Each section becomes two filter states in controllable canonical form,
integrated by the model's RK4 together with the motion; :func:`wk_sections` gives the
coefficients the kernel uses, and :func:`wk_response` evaluates exactly those coefficients.

Indices of the weighted acceleration a_w (ISO 2631-1 clause 6):

* ``ride_rms_w`` -- r.m.s. over the run (the basic method, eq. 1);
* ``vdv_w`` -- vibration dose value (integral of a_w^4 dt)^(1/4) (eq. 8);
* ``mtvv`` -- maximum transient vibration value: the largest running r.m.s. with integration
  time tau = 1 s, *exponential* averaging (the form ISO 2631-1 6.3.1 allows besides the linear
  one; it is one more state of the same ODE, and differs from the linear form by little for
  signals that vary slowly against tau);
* ``crest_factor_w`` -- max |a_w| / ride_rms_w.

ISO 2631-1 6.2.1: the basic method suffices for crest factors up to 9; above, and where
MTVV / a_w > 1.5 or VDV / (a_w T^(1/4)) > 1.75 (6.3.3), the additional methods (running r.m.s.
and VDV) apply. :func:`evaluation_method` states which.
"""

from __future__ import annotations

import cmath
import math

#: ISO 8041 parameters of Wk [Hz and 1].
WK_PARAMETERS = {"f1": 0.4, "Q1": 1.0 / math.sqrt(2.0), "f2": 100.0, "Q2": 1.0 / math.sqrt(2.0),
                 "f3": 12.5, "f4": 12.5, "Q4": 0.63, "f5": 2.37, "Q5": 0.91, "f6": 3.35,
                 "Q6": 0.91, "K": 1.0}
#: Integration time of the running r.m.s. behind MTVV [s] (ISO 2631-1 6.3.1).
MTVV_TAU = 1.0
#: ISO 2631-1 6.2.1 and 6.3.3 limits for the basic method.
CREST_LIMIT = 9.0
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75
N_SECTIONS = 4
#: Coefficients per section in the kernel's parameter vector: a0, a1, c1, c2, d.
SECTION_SIZE = 5


def wk_sections(par: dict | None = None) -> list[tuple[float, float, float, float, float]]:
    """The four sections of Wk as ``(a0, a1, c1, c2, d)``.

    Section ``H(s) = (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)`` in controllable canonical form::

        x1' = x2,   x2' = u - a0 x1 - a1 x2,   y = c1 x1 + c2 x2 + d u
        c1 = b0 - b2 a0,   c2 = b1 - b2 a1,   d = b2

    The gain K multiplies the last section.
    """
    q = dict(WK_PARAMETERS if par is None else par)
    w = {k: 2.0 * math.pi * q[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    # (b2, b1, b0, a1, a0) per section, all normalised to a monic denominator.
    raw = [
        (1.0, 0.0, 0.0, w["f1"] / q["Q1"], w["f1"] ** 2),
        (0.0, 0.0, w["f2"] ** 2, w["f2"] / q["Q2"], w["f2"] ** 2),
        (0.0, w["f4"] ** 2 / w["f3"], w["f4"] ** 2, w["f4"] / q["Q4"], w["f4"] ** 2),
        (1.0, w["f5"] / q["Q5"], w["f5"] ** 2, w["f6"] / q["Q6"], w["f6"] ** 2),
    ]
    out = []
    for i, (b2, b1, b0, a1, a0) in enumerate(raw):
        gain = q["K"] if i == len(raw) - 1 else 1.0
        out.append((a0, a1, gain * (b0 - b2 * a0), gain * (b1 - b2 * a1), gain * b2))
    return out


def wk_response(f: float) -> complex:
    """Complex response of the kernel's Wk sections at frequency ``f`` [Hz]."""
    s = 2j * math.pi * f
    h = 1.0 + 0.0j
    for a0, a1, c1, c2, d in wk_sections():
        h *= (c2 * s + c1) / (s * s + a1 * s + a0) + d
    return h


def wk_magnitude_phase(f: float) -> tuple[float, float]:
    """|Wk| [-] and its phase [degrees] at ``f`` [Hz]."""
    h = wk_response(f)
    return abs(h), math.degrees(cmath.phase(h))


def evaluation_method(crest_factor: float, ride_rms_w: float, mtvv: float, vdv_w: float,
                      duration: float) -> dict:
    """Which ISO 2631-1 evaluation applies to one run, with the ratios that decide it.

    Returns
    -------
    dict
        ``method`` ("basic" or "additional: running r.m.s. (MTVV) and VDV"), the crest factor,
        ``mtvv_ratio`` = MTVV / a_w and ``vdv_ratio`` = VDV / (a_w T^(1/4)), and ``reasons``.
    """
    mtvv_ratio = mtvv / ride_rms_w if ride_rms_w > 0 else 0.0
    vdv_ratio = vdv_w / (ride_rms_w * duration ** 0.25) if ride_rms_w > 0 else 0.0
    reasons = []
    if crest_factor > CREST_LIMIT:
        reasons.append(f"crest factor {crest_factor:.3g} > {CREST_LIMIT:g}")
    if mtvv_ratio > MTVV_RATIO_LIMIT:
        reasons.append(f"MTVV/a_w = {mtvv_ratio:.3g} > {MTVV_RATIO_LIMIT:g}")
    if vdv_ratio > VDV_RATIO_LIMIT:
        reasons.append(f"VDV/(a_w T^1/4) = {vdv_ratio:.3g} > {VDV_RATIO_LIMIT:g}")
    return {"method": "additional: running r.m.s. (MTVV) and VDV" if reasons else "basic",
            "crest_factor": crest_factor, "mtvv_ratio": mtvv_ratio, "vdv_ratio": vdv_ratio,
            "reasons": reasons}
