"""Equations of motion of the 4-DOF half truck and their fixed-step RK4 integration.

State ``s`` (37 entries):

======  =========  ======================================================================
 0      y_s        sprung-mass CG bounce [m] (up positive)
 1      theta      pitch [rad] (front up positive)
 2      y_uf       front unsprung displacement [m]
 3      y_ur       rear unsprung displacement [m]
 4-7    rates      of the four above [m/s, rad/s]
 8      Q_f        integral of F_tf^4 dt [N^4 s]
 9      Q_r        integral of F_tr^4 dt [N^4 s]
 10     Q_a2       integral of a_s^2 dt [m^2/s^3]
 11     Q_a4       integral of a_s^4 dt [m^4/s^7]
 12-19  x_wk       states of the four ISO 2631-1 Wk sections (``comfort.wk_sections``)
 20     Q_w2       integral of a_w^2 dt [m^2/s^3]
 21     Q_w4       integral of a_w^4 dt [m^4/s^7]
 22     E_w        exponential running mean square of a_w, tau = 1 s [m^2/s^4]
 23-25  front      integrals of f, f^2 and (1 - f)^4 dt, f = F_wf / W_f [s]
 26-28  rear       the same for f = F_wr / W_r
 29-30  Q_travel   integrals of defl_f^2 and defl_r^2 dt [m^2 s] (suspension travel r.m.s.)
 31-32  xi         front and rear air spring: air mass moved from the bellows into the
                   reservoir over the levelled bellows mass [1] (0 for a steel spring)
 33-34  c_lag      front and rear damper coefficient behind the valve's first-order lag
                   [N s/m] (controlled dampers with damper_lag > 0; else unused)
 35-36  Q_damper   integrals of the front and rear damper force squared dt [N^2 s]
======  =========  ======================================================================

``F_w* = k_t (y_u - y_r) + c_t (y_u' - y_r')`` is the dynamic wheel load (tyre spring and
damper), positive when the tyre extends, and ``W_*`` the static wheel load (sprung share plus
unsprung weight), so the load the wheel puts on the road is ``P = W - F_w``.

**Unilateral tyre (preloaded mode).** A tyre cannot pull on the road: where ``W - F_w`` would be
negative the wheel is airborne, the contact load is ``P = 0`` and the tyre's dynamic force is
``F_w = W`` (the wheel is in free flight under gravity and its suspension). The kernel does this
by clamping the dynamic load at ``P_LOAD_MAX`` = W; paper mode keeps the study's linear tyre
(``P_LOAD_MAX`` = inf), whose load may go negative. In both modes the time with ``W - F_w < 0``
(airborne, or a paper-mode tyre pulling) is accumulated per step in the peak vector from the
loads at the step's two ends (linear in between), so a lift-off that starts inside a step counts
from where it starts.

The quadratures ride along as extra states so that the running indices are integrated with the
same fourth-order accuracy as the motion, independently of how often a host samples outputs.

Suspension force (front; rear alike with k3, k4, c_sr), positive when it pulls body and wheel
together, with ``d = y_sf - y_uf`` and ``y_sf = y_s + a1 theta``::

    F_f = c_sf d' + k1 (d0 + d) + k2 (d0 + d)^3 - (k1 d0 + k2 d0^3)

A semi-active damper's force ``c d'`` (``c`` the control law's or an input's coefficient,
through the valve's lag for the law) is clipped to ``+-F_damper_max``; a passive one's is not.

``d0`` is the signed static deflection (0 in paper mode, the negative static compression in
preloaded mode, where gravity and the static forces cancel exactly). An air spring
(:mod:`.air_spring`, levelled: ``d0 = 0``) replaces the spring terms by ``-(F_air - F_0)``,
``F_air = (p_b - p_atm) A_e(-d)`` with ``p_b = p_0 ((1 - xi) V_0 / V_b)^n`` and ``F_0`` its value
at the design height; with a reservoir (``p_r = p_0 (1 + xi V_0 / V_r)^n``) ``xi`` follows the
pipe's law ``p_b - p_r = a xi' + b xi' |xi'|``. Then::

    m_s  y_s''  = -F_f - F_r
    I_s  th''   = -a1 F_f + a2 F_r
    m_uf y_uf'' =  F_f - min(F_wf, P_LOAD_MAX_F)
    m_ur y_ur'' =  F_r - min(F_wr, P_LOAD_MAX_R)
"""

from __future__ import annotations

import math

from . import _jit
from ._jit import kernel
from .air_spring import (A_AREA, A_F0, A_FLAG, A_LAM, A_N, A_P0, A_SLOPE, A_TURB, A_VOLUME,
                         A_VRATIO, AIR_SIZE, P_ATM)
from .comfort import MTVV_TAU, N_SECTIONS, SECTION_SIZE, wk_sections
from .control import hybrid_coefficient

N_STATE = 37
S_WK = 12  # first Wk filter state
S_QW2, S_QW4, S_EW = 20, 21, 22
S_LOAD_F, S_LOAD_R = 23, 26  # first of the three wheel-load integrals per axle
S_TRAVEL_F, S_TRAVEL_R = 29, 30  # integrals of the squared suspension travels
S_GAS_F, S_GAS_R = 31, 32  # the air springs' moved air (xi)
S_COEF_F, S_COEF_R = 33, 34  # the lagged damper coefficients
S_FORCE_F, S_FORCE_R = 35, 36  # integrals of the squared damper forces
#: The quadratures (running integrals behind the indices): what an analysis window restarts.
QUADRATURES = (8, 9, 10, 11, S_QW2, S_QW4, 23, 24, 25, 26, 27, 28, S_TRAVEL_F, S_TRAVEL_R,
               S_FORCE_F, S_FORCE_R)

# Layout of the vehicle-parameter vector.
(P_MS, P_IS, P_MUF, P_MUR, P_A1, P_A2, P_KTF, P_KTR, P_CTF, P_CTR,
 P_K1, P_K2, P_K3, P_K4, P_CSF, P_CSR, P_D0F, P_D0R,
 P_INV_MS, P_INV_IS, P_INV_MUF, P_INV_MUR, P_INV_WF, P_INV_WR, P_INV_TAU,
 P_LOAD_MAX_F, P_LOAD_MAX_R, P_F0F, P_F0R) = range(29)
P_WK = 29  # the Wk sections' coefficients, SECTION_SIZE per section
# After the Wk sections: the damper control (P_CONTROLLED 1: the hybrid law of
# halftruck_phys.control sets each damper's coefficient at every evaluation; 0: P_CSF, P_CSR),
# the reciprocal of the valve's lag (0: none) and the dampers' force limit (inf: none).
P_CONTROLLED = P_WK + N_SECTIONS * SECTION_SIZE
(P_GSKYF, P_GSKYR, P_GGNDF, P_GGNDR, P_CMIN, P_CMAX, P_INV_LAG,
 P_FORCE_MAX) = range(P_CONTROLLED + 1, P_CONTROLLED + 9)
# After the control: one air-spring block per axle (halftruck_phys.air_spring.coefficients;
# all zero for a steel spring).
P_AIR_F = P_CONTROLLED + 9
P_AIR_R = P_AIR_F + AIR_SIZE
N_PARAMS = P_AIR_R + AIR_SIZE
#: The damper-control parameters of the vector, in its order (after P_CONTROLLED).
CONTROL_NAMES = ("G_sky_f", "G_sky_r", "G_gnd_f", "G_gnd_r", "c_min", "c_max")
VEHICLE_NAMES = ("m_s", "I_s", "m_uf", "m_ur", "a1", "a2", "k_tf", "k_tr", "c_tf", "c_tr",
                 "k1", "k2", "k3", "k4", "c_sf", "c_sr")

# Layout of the running-peak vector; PK_A_LAST is not a peak but a_s at the final state.
# PK_EW is the largest E_w (the square of MTVV). PK_LIFT_F/R are not peaks either: the time
# [s] each wheel has spent with W - F_w < 0 (airborne).
PK_AS, PK_DEFLF, PK_DEFLR, PK_A_LAST, PK_AW, PK_EW, PK_LIFT_F, PK_LIFT_R = range(8)
N_PEAKS = 8


def param_vector(p: dict, d0f: float = 0.0, d0r: float = 0.0,
                 wheel_loads: tuple[float, float] = (1.0, 1.0), unilateral: bool = False,
                 controlled: bool = False, air: tuple = (None, None),
                 force_max: float = math.inf):
    """Pack the vehicle parameters, signed static deflections [m], static wheel loads [N],
    the Wk coefficients, the damper control and the air springs into the kernel vector;
    ``unilateral``: the tyres leave the road instead of pulling on it (preloaded mode);
    ``controlled``: the control law sets the damper coefficients (``damping = 2``), through
    the valve's lag ``damper_lag`` [s]; ``air``: the front and rear
    :class:`~.air_spring.AirSpring` (None: steel); ``force_max``: the dampers' force limit
    [N] (inf: none, a passive damper)."""
    v = [float(p[name]) for name in VEHICLE_NAMES]
    # Reciprocals: a multiply is several times cheaper than a divide in the inner loop.
    v += [d0f, d0r, 1.0 / p["m_s"], 1.0 / p["I_s"], 1.0 / p["m_uf"], 1.0 / p["m_ur"],
          1.0 / wheel_loads[0], 1.0 / wheel_loads[1], 1.0 / MTVV_TAU]
    v += [float(wheel_loads[0]), float(wheel_loads[1])] if unilateral else [math.inf, math.inf]
    # The springs' force at the static deflection, k d0 + k' d0^3 (the same operations in the
    # same order as the kernel would do them: computed once, not at every evaluation).
    v += [v[P_K1] * d0f + v[P_K2] * d0f * d0f * d0f, v[P_K3] * d0r + v[P_K4] * d0r * d0r * d0r]
    v += _WK_COEFFICIENTS
    v += [1.0 if controlled else 0.0]
    v += [float(p.get(name, 0.0)) for name in CONTROL_NAMES]
    lag = float(p.get("damper_lag", 0.0)) if controlled else 0.0
    v += [1.0 / lag if lag > 0.0 else 0.0, float(force_max)]
    for spring in air:
        v += spring.coefficients() if spring is not None else [0.0] * AIR_SIZE
    return _jit.array(v)


#: The Wk sections' coefficients in the kernel vector's order (constants: computed once).
_WK_COEFFICIENTS = [c for section in wk_sections() for c in section]


def work_arrays() -> tuple:
    """Scratch for :func:`integrate`: the four RK4 stages and the trial state."""
    return tuple(_jit.zeros(N_STATE) for _ in range(5))


@kernel(inline=True)
def deflection_front(s, p):
    """Front suspension deflection ``y_s + a1 theta - y_uf`` [m], extension positive."""
    return s[0] + p[P_A1] * s[1] - s[2]


@kernel(inline=True)
def deflection_rear(s, p):
    """Rear suspension deflection ``y_s - a2 theta - y_ur`` [m], extension positive."""
    return s[0] - p[P_A2] * s[1] - s[3]


@kernel(inline=True)
def tyre_force_front(s, p, road, r):
    """Front dynamic tyre force ``k_tf (y_uf - y_rf)`` [N] with the road of row ``r``."""
    return p[P_KTF] * (s[2] - road[4 * r])


@kernel(inline=True)
def tyre_force_rear(s, p, road, r):
    """Rear dynamic tyre force ``k_tr (y_ur - y_rr)`` [N] with the road of row ``r``."""
    return p[P_KTR] * (s[3] - road[4 * r + 2])


@kernel(inline=True)
def wheel_load_front(s, p, road, r):
    """Front dynamic wheel load ``k_tf (y_uf - y_rf) + c_tf (y_uf' - y_rf')`` [N] of a tyre on
    the road (unclamped: above W_f the wheel is airborne, see :func:`contact`)."""
    return tyre_force_front(s, p, road, r) + p[P_CTF] * (s[6] - road[4 * r + 1])


@kernel(inline=True)
def wheel_load_rear(s, p, road, r):
    """Rear dynamic wheel load ``k_tr (y_ur - y_rr) + c_tr (y_ur' - y_rr')`` [N] (unclamped)."""
    return tyre_force_rear(s, p, road, r) + p[P_CTR] * (s[7] - road[4 * r + 3])


@kernel(inline=True)
def contact(tyre, load, load_max):
    """The tyre spring's and the whole tyre's dynamic force [N] as the road sees them.

    ``tyre`` is the spring part k_t (y_u - y_r), ``load`` the spring and damper F_w, and
    ``load_max`` the static wheel load W (unilateral tyre) or inf (the study's linear tyre).
    Airborne (``load > load_max``: the contact load W - F_w would be negative) both are W,
    the contact load is 0."""
    if load > load_max:
        return load_max, load_max
    return tyre, load


@kernel(inline=True)
def weighted(s, p, u):
    """Wk-weighted acceleration a_w [m/s^2] from the filter states and the input ``u``."""
    for j in range(N_SECTIONS):
        o = S_WK + 2 * j
        q = P_WK + SECTION_SIZE * j
        u = p[q + 2] * s[o] + p[q + 3] * s[o + 1] + p[q + 4] * u
    return u


@kernel(inline=True)
def comfort_derivatives(s, p, u, ds):
    """Derivatives of the Wk states and the a_w quadratures (``ds[12:23]``) for input ``u``;
    returns a_w, the last section's output.

    The sections run in series: each one's output is the next one's input.
    """
    for j in range(N_SECTIONS):
        o = S_WK + 2 * j
        q = P_WK + SECTION_SIZE * j
        x1 = s[o]
        x2 = s[o + 1]
        ds[o] = x2
        ds[o + 1] = u - p[q] * x1 - p[q + 1] * x2
        u = p[q + 2] * x1 + p[q + 3] * x2 + p[q + 4] * u
    aw2 = u * u
    ds[S_QW2] = aw2
    ds[S_QW4] = aw2 * aw2
    ds[S_EW] = (aw2 - s[S_EW]) * p[P_INV_TAU]
    return u


@kernel(inline=True)
def air_pressures(d, xi, p, o):
    """Absolute bellows and reservoir pressures [Pa] of the air-spring block at ``p[o:]`` at
    deflection ``d`` [m] (extension positive) and moved air ``xi``; NaN beyond the bellows'
    travel: in compression where its volume is exhausted, in extension where its gauge
    pressure falls to zero (a rolling lobe cannot pull), at either end where its effective
    area vanishes. There is no bump stop: the run stops there, and the model names the end
    (:meth:`halftruck_phys.model.HalfTruckModel.advance`)."""
    x = -d
    v_b = p[o + A_VOLUME] - x * (p[o + A_AREA] + 0.5 * p[o + A_SLOPE] * x)
    rest = 1.0 - xi
    if v_b <= 0.0 or rest <= 0.0 or p[o + A_AREA] + p[o + A_SLOPE] * x <= 0.0:
        return math.nan, math.nan
    p_b = p[o + A_P0] * (rest * p[o + A_VOLUME] / v_b) ** p[o + A_N]
    if p_b <= P_ATM:
        return math.nan, math.nan
    ratio = p[o + A_VRATIO]
    if ratio == 0.0:
        return p_b, p_b
    filled = 1.0 + xi * ratio
    if filled <= 0.0:
        return math.nan, math.nan
    return p_b, p[o + A_P0] * filled ** p[o + A_N]


@kernel(inline=True)
def air_spring(d, xi, p, o):
    """The air spring's suspension force [N] (as the steel spring's terms: pulling body and
    wheel together when positive, 0 at the design height) at deflection ``d`` and moved air
    ``xi``, and ``xi'`` [1/s] (the pipe's flow law solved for the flow); the caller stores
    ``xi'`` with the other derivatives at the end (see :func:`damper_coefficients`). Both
    NaN beyond the bellows' travel (:func:`air_pressures`): the NaN rate marks the axle."""
    p_b, p_r = air_pressures(d, xi, p, o)
    if p_b != p_b:
        return math.nan, math.nan
    rate = 0.0
    if p[o + A_VRATIO] != 0.0:
        dp = p_b - p_r
        a = p[o + A_LAM]
        # p_b - p_r = a f + b f |f| for the flow f: the root of the quadratic, in the form
        # without cancellation (2 c / (a + sqrt(a^2 + 4 b c)), exact at b = 0 too).
        f = 2.0 * abs(dp) / (a + math.sqrt(a * a + 4.0 * p[o + A_TURB] * abs(dp)))
        rate = f if dp >= 0.0 else -f
    area = p[o + A_AREA] - p[o + A_SLOPE] * d
    return p[o + A_F0] - (p_b - P_ATM) * area, rate


@kernel(inline=True)
def commanded_coefficients(s, p):
    """The front and rear damper coefficients [N s/m] the control law commands at state ``s``
    from the body velocity above each axle and the unsprung velocity."""
    v_sf = s[4] + p[P_A1] * s[5]
    v_sr = s[4] - p[P_A2] * s[5]
    return (hybrid_coefficient(p[P_GSKYF], p[P_GGNDF], v_sf, s[6], p[P_CMIN], p[P_CMAX]),
            hybrid_coefficient(p[P_GSKYR], p[P_GGNDR], v_sr, s[7], p[P_CMIN], p[P_CMAX]))


@kernel(inline=True)
def damper_coefficients(s, p):
    """The front and rear damper coefficients [N s/m] in use at state ``s`` and their rates
    [N s/m / s]: with the control law (``P_CONTROLLED``) its command, or with a lag the
    valve's coefficient, which follows the command as ``c' = (c_cmd - c) / damper_lag``; else
    the vector's c_sf, c_sr (passive, or an external input the model wrote there), at rest."""
    # The rates are returned, not written into ds here: a store to ds ahead of the rest of
    # the derivatives makes the compiler reload every state it reads after it (ds might alias
    # s), which cost the passive steel truck a third of its speed (measured).
    if p[P_CONTROLLED] == 0.0:
        return p[P_CSF], p[P_CSR], 0.0, 0.0
    c_f, c_r = commanded_coefficients(s, p)
    inv_lag = p[P_INV_LAG]
    if inv_lag == 0.0:
        return c_f, c_r, 0.0, 0.0
    return (s[S_COEF_F], s[S_COEF_R], (c_f - s[S_COEF_F]) * inv_lag,
            (c_r - s[S_COEF_R]) * inv_lag)


@kernel(inline=True)
def damper_force(c, rate, force_max):
    """The damper's force ``c rate`` [N] clipped to ``+-force_max`` (its saturation)."""
    f = c * rate
    if f > force_max:
        return force_max
    if f < -force_max:
        return -force_max
    return f


@kernel(inline=True)
def derivatives(s, p, pa, pc, road, r, ds):
    """Time derivative of the state; returns the sprung-mass CG acceleration a_s and its Wk
    weighting a_w [m/s^2].

    ``road[4r:4r+4]`` holds y_rf, y_rf', y_rr, y_rr' at the time of this evaluation. ``p`` is
    the parameter vector or its first :data:`P_AIR_F` entries as :func:`_held`'s tuple, ``pa``
    the whole vector, where the air springs' blocks are read (only when an axle has one: a
    steel truck's inner loop holds no more values than it reads). ``pc``: the vector again
    when the dampers are semi-active (controlled or an external input: coefficients from the
    law or the input, the valve's lag, the force limit), None for passive dampers, whose
    force is then compiled as the plain ``c_s d'`` (no law, lag or clipping code).
    """
    a1 = p[P_A1]
    a2 = p[P_A2]
    d_f = deflection_front(s, p)
    d_r = deflection_rear(s, p)
    # The same lever arms on the rates: d/dt of the two deflections above.
    dd_f = s[4] + a1 * s[5] - s[6]
    dd_r = s[4] - a2 * s[5] - s[7]
    d0f = p[P_D0F]
    d0r = p[P_D0R]
    ef = d0f + d_f
    er = d0r + d_r
    if pc is None:  # passive dampers: no command, no valve to lag, no force limit
        fd_f = p[P_CSF] * dd_f
        fd_r = p[P_CSR] * dd_r
        rate_c_f = 0.0
        rate_c_r = 0.0
    else:
        c_f, c_r, rate_c_f, rate_c_r = damper_coefficients(s, p)
        fd_f = damper_force(c_f, dd_f, p[P_FORCE_MAX])
        fd_r = damper_force(c_r, dd_r, p[P_FORCE_MAX])
    f_f = fd_f + p[P_K1] * ef + p[P_K2] * ef * ef * ef - p[P_F0F]
    f_r = fd_r + p[P_K3] * er + p[P_K4] * er * er * er - p[P_F0R]
    rate_xi_f = 0.0
    rate_xi_r = 0.0
    if pa is not None:  # None: a steel truck, compiled without the air springs' code
        if pa[P_AIR_F + A_FLAG] != 0.0:
            f_air, rate_xi_f = air_spring(d_f, s[S_GAS_F], pa, P_AIR_F)
            f_f = fd_f + f_air
        if pa[P_AIR_R + A_FLAG] != 0.0:
            f_air, rate_xi_r = air_spring(d_r, s[S_GAS_R], pa, P_AIR_R)
            f_r = fd_r + f_air
    tyre_f, load_f = contact(tyre_force_front(s, p, road, r), wheel_load_front(s, p, road, r),
                             p[P_LOAD_MAX_F])
    tyre_r, load_r = contact(tyre_force_rear(s, p, road, r), wheel_load_rear(s, p, road, r),
                             p[P_LOAD_MAX_R])
    a_s = -(f_f + f_r) * p[P_INV_MS]
    ds[0] = s[4]
    ds[1] = s[5]
    ds[2] = s[6]
    ds[3] = s[7]
    ds[4] = a_s
    ds[5] = (-a1 * f_f + a2 * f_r) * p[P_INV_IS]
    ds[6] = (f_f - load_f) * p[P_INV_MUF]
    ds[7] = (f_r - load_r) * p[P_INV_MUR]
    tf2 = tyre_f * tyre_f
    tr2 = tyre_r * tyre_r
    a2s = a_s * a_s
    ds[8] = tf2 * tf2
    ds[9] = tr2 * tr2
    ds[10] = a2s
    ds[11] = a2s * a2s
    a_w = comfort_derivatives(s, p, a_s, ds)
    _load_integrands(load_f * p[P_INV_WF], ds, S_LOAD_F)
    _load_integrands(load_r * p[P_INV_WR], ds, S_LOAD_R)
    ds[S_TRAVEL_F] = d_f * d_f
    ds[S_TRAVEL_R] = d_r * d_r
    ds[S_FORCE_F] = fd_f * fd_f
    ds[S_FORCE_R] = fd_r * fd_r
    ds[S_GAS_F] = rate_xi_f
    ds[S_GAS_R] = rate_xi_r
    if pc is not None:  # passive: the lagged coefficients are neither read nor advanced
        ds[S_COEF_F] = rate_c_f
        ds[S_COEF_R] = rate_c_r
    return a_s, a_w


@kernel(inline=True)
def _load_integrands(f, ds, o):
    """f, f^2 and (1 - f)^4 of the relative dynamic wheel load f = F_w / W into ``ds[o:o+3]``:
    ``W (1 - f)`` is the load on the road."""
    ds[o] = f
    ds[o + 1] = f * f
    t = (1.0 - f) * (1.0 - f)
    ds[o + 2] = t * t


@kernel(inline=True)
def relative_contact_loads(s, p, road, r):
    """``1 - F_w / W`` of both wheels (unclamped) at road row ``r``: the load on the road over
    its static value, negative where the tyre would pull (airborne)."""
    return (1.0 - wheel_load_front(s, p, road, r) * p[P_INV_WF],
            1.0 - wheel_load_rear(s, p, road, r) * p[P_INV_WR])


@kernel(inline=True)
def _negative_time(h, q0, q1):
    """Time [s] within a step of length ``h`` that a quantity linear from ``q0`` to ``q1`` is
    below zero."""
    if q0 >= 0.0 and q1 >= 0.0:
        return 0.0
    if q0 < 0.0 and q1 < 0.0:
        return h
    if q0 < 0.0:
        return h * q0 / (q0 - q1)
    return h * q1 / (q1 - q0)


@kernel(inline=True)
def _update_peaks(s, p, a_s, a_w, peaks):
    aa = abs(a_s)
    if aa > peaks[PK_AS]:
        peaks[PK_AS] = aa
    aw = abs(a_w)
    if aw > peaks[PK_AW]:
        peaks[PK_AW] = aw
    if s[S_EW] > peaks[PK_EW]:
        peaks[PK_EW] = s[S_EW]
    df = abs(deflection_front(s, p))
    if df > peaks[PK_DEFLF]:
        peaks[PK_DEFLF] = df
    dr = abs(deflection_rear(s, p))
    if dr > peaks[PK_DEFLR]:
        peaks[PK_DEFLR] = dr


#: The signals :func:`fill_signals` writes, in its order.
SIGNAL_NAMES = ("y_s", "theta", "y_uf", "y_ur", "y_rf", "y_rr", "a_s", "F_tf", "F_tr", "defl_f",
                "defl_r", "a_w", "F_wf", "F_wr", "P_f", "P_r", "v_rf", "v_rr", "v_sf", "v_sr",
                "v_uf", "v_ur", "c_f", "c_r", "p_air_f", "p_air_r", "p_reservoir_f",
                "p_reservoir_r")


@kernel
def fill_signals(s, p, road, ds, out):
    """Write the :data:`SIGNAL_NAMES` at state ``s`` with road inputs ``road[0:4]`` into
    ``out`` in one call (a host reading outputs every step would otherwise pay one kernel
    call per signal). ``ds`` is scratch of :data:`N_STATE` entries."""
    a_s, a_w = derivatives(s, p, p, p, road, 0, ds)
    out[0] = s[0]
    out[1] = s[1]
    out[2] = s[2]
    out[3] = s[3]
    out[4] = road[0]
    out[5] = road[2]
    out[6] = a_s
    out[7] = tyre_force_front(s, p, road, 0)
    out[8] = tyre_force_rear(s, p, road, 0)
    out[9] = deflection_front(s, p)
    out[10] = deflection_rear(s, p)
    out[11] = a_w
    tf, lf = contact(out[7], wheel_load_front(s, p, road, 0), p[P_LOAD_MAX_F])
    tr, lr = contact(out[8], wheel_load_rear(s, p, road, 0), p[P_LOAD_MAX_R])
    out[7] = tf
    out[8] = tr
    out[12] = lf
    out[13] = lr
    out[14] = 1.0 / p[P_INV_WF] - lf
    out[15] = 1.0 / p[P_INV_WR] - lr
    out[16] = road[1]
    out[17] = road[3]
    out[18] = s[4] + p[P_A1] * s[5]
    out[19] = s[4] - p[P_A2] * s[5]
    out[20] = s[6]
    out[21] = s[7]
    c_f, c_r = damper_coefficients(s, p)[:2]
    out[22] = c_f
    out[23] = c_r
    out[24] = out[25] = out[26] = out[27] = 0.0
    if p[P_AIR_F + A_FLAG] != 0.0:
        p_b, p_r = air_pressures(out[9], s[S_GAS_F], p, P_AIR_F)
        out[24] = p_b - P_ATM
        out[26] = p_r - P_ATM
    if p[P_AIR_R + A_FLAG] != 0.0:
        p_b, p_r = air_pressures(out[10], s[S_GAS_R], p, P_AIR_R)
        out[25] = p_b - P_ATM
        out[27] = p_r - P_ATM


@kernel
def fill_stage_times(boundaries, n, out):
    """Write the road-table times :func:`integrate` reads for ``boundaries[0:n]`` into ``out``.

    Row ``2i`` is the start of step ``i``, ``2i+1`` its midpoint, ``2i+2`` its end.
    """
    out[0] = boundaries[0]
    for i in range(n - 1):
        out[2 * i + 1] = 0.5 * (boundaries[i] + boundaries[i + 1])
        out[2 * i + 2] = boundaries[i + 1]


def stage_times(boundaries):
    """Times of the road table that :func:`integrate` reads: each step's start, midpoint, end."""
    n = len(boundaries)
    out = _jit.empty(2 * n - 1)
    fill_stage_times(boundaries, n, out)
    return out


@kernel
def fill_step_grid(t0, t_end, start, h, k_first, k_last, inner, n_inner, slack, out):
    """Write the sorted step boundaries from ``t0`` to ``t_end`` [s] into ``out``; return count.

    The boundaries are ``t0``, the grid points ``start + k h`` for ``k_first <= k <= k_last``,
    the sorted ``inner[0:n_inner]`` (all strictly between ``t0`` and ``t_end``) and ``t_end``; a
    point within ``slack`` [s] of the one before it is dropped, and the last is exactly
    ``t_end``. ``out`` must hold ``k_last - k_first + 3 + n_inner`` entries.
    """
    out[0] = t0
    n = 1
    j = 0
    k = k_first
    while k <= k_last or j < n_inner:
        if k > k_last or (j < n_inner and inner[j] <= start + k * h):
            x = inner[j]
            j += 1
        else:
            x = start + k * h
            k += 1
        if x - out[n - 1] > slack:
            out[n] = x
            n += 1
    if t_end - out[n - 1] > slack:
        out[n] = t_end
        n += 1
    else:
        out[n - 1] = t_end
    return n


@kernel(inline=True)
def _held(p):
    """The parameter vector as a tuple: the compiler then keeps its values in registers instead
    of reloading them after every store into a state array (which it cannot prove is not
    ``p``). Only the entries before the air springs' blocks (:data:`P_AIR_F`): those a
    steel truck's steps read."""
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11],
            p[12], p[13], p[14], p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22],
            p[23], p[24], p[25], p[26], p[27], p[28], p[29], p[30], p[31], p[32], p[33],
            p[34], p[35], p[36], p[37], p[38], p[39], p[40], p[41], p[42], p[43], p[44],
            p[45], p[46], p[47], p[48], p[49], p[50], p[51], p[52], p[53], p[54], p[55],
            p[56], p[57])


@kernel(inline=True)
def _stage(s, h, k, tmp, pc):
    """``tmp = s + h k`` on the states :func:`derivatives` reads (the motion, the Wk filter,
    E_w, the air springs' moved air and, with semi-active dampers (``pc`` not None), the
    lagged damper coefficients); the quadratures, which nothing reads, are left as they
    are."""
    for j in range(8):
        tmp[j] = s[j] + h * k[j]
    for j in range(S_WK, S_EW + 1):
        tmp[j] = s[j] + h * k[j]
    tmp[S_GAS_F] = s[S_GAS_F] + h * k[S_GAS_F]
    tmp[S_GAS_R] = s[S_GAS_R] + h * k[S_GAS_R]
    if pc is not None:
        tmp[S_COEF_F] = s[S_COEF_F] + h * k[S_COEF_F]
        tmp[S_COEF_R] = s[S_COEF_R] + h * k[S_COEF_R]


#: Layout of the decay-trace recorder vector of :func:`integrate`: the time [s] of the next
#: sample (inf: no trace), the sampling interval [s], the samples taken, the level [m] the
#: trace is taken about, the time of sample 0 [s] and the slack [s] of a step end that is the
#: sample's time.
RC_NEXT, RC_INTERVAL, RC_COUNT, RC_LEVEL, RC_START, RC_SLACK = range(6)
N_RECORDER = 6


def recorder(interval: float = 0.0, level: float = 0.0, start: float = 0.0):
    """A recorder vector for :func:`integrate`; ``interval`` 0: records nothing."""
    v = [math.inf if interval == 0.0 else start, interval, 0.0, level, start, 1e-9 * interval]
    return _jit.array(v)


@kernel(inline=True)
def decay_sample(s, p, level):
    """The body's displacement directly above the rear axle, ``y_s - a2 theta``, about
    ``level`` [m]: the trace of the Annex II test (:mod:`halftruck_phys.decay`)."""
    return s[0] - p[P_A2] * s[1] - level


@kernel
def integrate(s, boundaries, p, road, peaks, work, trace, rec, pa, pc):
    """Advance ``s`` in place by classical RK4 steps between consecutive ``boundaries`` [s].

    ``road`` is the flat table of road inputs at :func:`stage_times` (four entries a row): row
    ``2i`` at the start of step ``i``, ``2i+1`` at its midpoint, ``2i+2`` at its end. ``work``
    is the scratch of :func:`work_arrays`. ``peaks`` is updated at the end
    of every step, and ``peaks[PK_A_LAST]`` receives the acceleration at the final state (with a
    single boundary: at the given state, which is how callers evaluate it without stepping).
    ``trace`` receives :func:`decay_sample` at every step end that is a sample time of the
    :func:`recorder` ``rec`` (sample times must be step boundaries: the model puts them on the
    step grid), while it has room. ``pa``: the parameter vector again when an axle has an air
    spring, None for a steel truck (whose steps are then compiled without the air springs'
    code: their calls cost a steel truck a fifth of its speed even where never taken); ``pc``
    likewise the vector for semi-active dampers (``damping`` controlled or external), None for
    passive ones (compiled without the control law, the valve's lag and the force limit).

    Returns
    -------
    int
        The number of steps completed. When a step produces a non-finite state, ``s`` keeps the
        last finite state and the count of the steps before it is returned.
    """
    n_steps = len(boundaries) - 1
    k1, k2, k3, k4, tmp = work
    p = _held(p)
    n = N_STATE
    # The recorder's fields as locals: the loop then tests one register per step.
    next_sample = rec[RC_NEXT] - rec[RC_SLACK]
    taken = int(rec[RC_COUNT])
    room = len(trace)
    # The slope at the end of one step is the first stage of the next (FSAL), and it also
    # gives the end-of-step acceleration for the peaks: four evaluations per step, not five.
    peaks[PK_A_LAST] = derivatives(s, p, pa, pc, road, 0, k1)[0]
    qf, qr = relative_contact_loads(s, p, road, 0)
    for i in range(n_steps):
        h = boundaries[i + 1] - boundaries[i]
        half = 0.5 * h
        sixth = h / 6.0
        r = 2 * i
        # The stages need only the states the derivatives read (motion, Wk filter, E_w); the
        # quadratures enter the final combination alone.
        _stage(s, half, k1, tmp, pc)
        derivatives(tmp, p, pa, pc, road, r + 1, k2)
        _stage(s, half, k2, tmp, pc)
        derivatives(tmp, p, pa, pc, road, r + 1, k3)
        _stage(s, h, k3, tmp, pc)
        derivatives(tmp, p, pa, pc, road, r + 2, k4)
        finite = True
        # Passive dampers: the lagged coefficients (S_COEF_F, S_COEF_R) stay as they are.
        top = n if pc is not None else S_COEF_F
        for j in range(top):
            tmp[j] = s[j] + sixth * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
            if not math.isfinite(tmp[j]):
                finite = False
        if pc is None:
            for j in range(S_FORCE_F, n):
                tmp[j] = s[j] + sixth * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
                if not math.isfinite(tmp[j]):
                    finite = False
        if not finite:
            return i
        for j in range(top):
            s[j] = tmp[j]
        if pc is None:
            for j in range(S_FORCE_F, n):
                s[j] = tmp[j]
        a_end, aw_end = derivatives(s, p, pa, pc, road, r + 2, k1)
        _update_peaks(s, p, a_end, aw_end, peaks)
        if boundaries[i + 1] >= next_sample and taken < room:
            trace[taken] = decay_sample(s, p, rec[RC_LEVEL])
            taken += 1
            rec[RC_COUNT] = taken
            rec[RC_NEXT] = rec[RC_START] + taken * rec[RC_INTERVAL]
            next_sample = rec[RC_NEXT] - rec[RC_SLACK]
        peaks[PK_A_LAST] = a_end
        qf1, qr1 = relative_contact_loads(s, p, road, r + 2)
        peaks[PK_LIFT_F] += _negative_time(h, qf, qf1)
        peaks[PK_LIFT_R] += _negative_time(h, qr, qr1)
        qf = qf1
        qr = qr1
    return n_steps


@kernel
def weigh_signal(s, boundaries, p, u, peaks, work):
    """RK4 of the comfort states alone (``s[12:23]``) driven by a given input signal.

    ``u[2i]``, ``u[2i+1]``, ``u[2i+2]`` are the input [m/s^2] at the start, midpoint and end
    of step ``i`` (as :func:`stage_times`). The same section code as :func:`derivatives`: this
    is how the weighting and its indices are tested against closed forms for a given input.
    ``peaks[PK_AW]`` and ``peaks[PK_EW]`` are updated at every step end.
    """
    k1, k2, k3, k4, tmp = work
    for i in range(len(boundaries) - 1):
        h = boundaries[i + 1] - boundaries[i]
        r = 2 * i
        comfort_derivatives(s, p, u[r], k1)
        for j in range(S_WK, S_EW + 1):
            tmp[j] = s[j] + 0.5 * h * k1[j]
        comfort_derivatives(tmp, p, u[r + 1], k2)
        for j in range(S_WK, S_EW + 1):
            tmp[j] = s[j] + 0.5 * h * k2[j]
        comfort_derivatives(tmp, p, u[r + 1], k3)
        for j in range(S_WK, S_EW + 1):
            tmp[j] = s[j] + h * k3[j]
        comfort_derivatives(tmp, p, u[r + 2], k4)
        for j in range(S_WK, S_EW + 1):
            s[j] = s[j] + h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        aw = abs(weighted(s, p, u[r + 2]))
        if aw > peaks[PK_AW]:
            peaks[PK_AW] = aw
        if s[S_EW] > peaks[PK_EW]:
            peaks[PK_EW] = s[S_EW]
