"""Semi-active damper control: the sky-hook / ground-hook (hybrid) law.

A semi-active damper can only dissipate: it sets its coefficient ``c`` in ``[c_min, c_max]``
and its force is ``c v_rel`` with ``v_rel = v_s - v_u`` the extension rate of the suspension
(body velocity above the axle minus the unsprung velocity). The ideal dampers it imitates are

* **sky-hook** (Karnopp, Crosby and Harwood 1974): a damper ``G_sky`` from the body to the
  sky, whose force on the body is ``-G_sky v_s``;
* **ground-hook** (Valasek, Novak, Sika and Vaculin 1997, "Extended ground-hook - new concept
  of semi-active control of truck's suspension", *Vehicle System Dynamics* 27 (5-6),
  289-303): a damper ``G_gnd`` from the wheel to the ground, whose force on the wheel is
  ``-G_gnd v_u``, aimed at the dynamic tyre force.

The suspension damper pulls body and wheel together with ``c v_rel`` (on the body ``-c
v_rel``, on the wheel ``+c v_rel``), so the coefficient that gives the sum of the two ideal
forces is ``c = (G_sky v_s - G_gnd v_u) / v_rel``. Where that is negative (the damper would
have to push energy in) or ``v_rel = 0``, a semi-active damper does the least it can, ``c_min``;
above ``c_max`` it saturates::

    c = clip((G_sky v_s - G_gnd v_u) / (v_s - v_u), c_min, c_max)

``G_gnd = 0`` is sky-hook, ``G_sky = 0`` ground-hook, both the hybrid. The law is the same
code in the model (``damping = 2``, evaluated at every solver stage) and in the controller FMU
(sampled at its communication points).
"""

from __future__ import annotations

from ._jit import kernel


#: Beyond this a difference or product of velocities and gains may have overflowed.
_LARGE = 1e300


@kernel(inline=True)
def clip_coefficient(c, c_min, c_max):
    """``c`` clipped to ``[c_min, c_max]`` [N s/m]."""
    if c > c_max:
        return c_max
    if c < c_min:
        return c_min
    return c


@kernel(inline=True)
def hybrid_coefficient(g_sky, g_gnd, v_s, v_u, c_min, c_max):
    """The damper coefficient [N s/m] of the hybrid law for body velocity ``v_s`` and
    unsprung velocity ``v_u`` [m/s] (both up positive) with gains ``g_sky``, ``g_gnd``
    [N s/m]."""
    v_rel = v_s - v_u
    demand = g_sky * v_s - g_gnd * v_u
    if not (abs(v_rel) <= _LARGE and abs(demand) <= _LARGE):
        # Finite velocities whose difference or demand overflows (1.7e308 against -1.7e308):
        # the same ratio from the velocities scaled by the larger, so inf / inf is no NaN.
        m = max(abs(v_s), abs(v_u))
        v_rel = v_s / m - v_u / m
        demand = g_sky * (v_s / m) - g_gnd * (v_u / m)
    if demand * v_rel <= 0.0:
        return c_min
    return clip_coefficient(demand / v_rel, c_min, c_max)
