"""The load case: the sprung body of a truck carrying a fraction of its payload.

The vehicle parameters ``m_s``, ``I_s``, ``a1``, ``a2`` are the laden truck's (the study's
Table 1). The laden body is the tare body plus the payload: a uniform load of mass ``m_p``
(``payload``) and length ``L`` (``payload_length``) whose centre of gravity lies ``x_p``
(``payload_x``) behind the laden CG. With the laden CG at ``x = 0`` (rearward positive):

* tare: ``m_e = m_s - m_p`` at ``x_e = -m_p x_p / m_e`` (the laden CG is the two's centre), its
  inertia about its own CG ``I_e = I_s - m_p L^2 / 12 - m_p x_p^2 - m_e x_e^2`` (parallel axes);
* at load fraction ``phi`` (``load``) the payload is ``phi m_p``, spread over the same length at
  the same place (a lighter load of the same goods). The body then has ``m = m_e + phi m_p``, its
  CG at ``x_c = (m_e x_e + phi m_p x_p) / m = (1 - phi) m_e x_e / m``, the inertia
  ``I = I_e + m_e (x_e - x_c)^2 + phi m_p L^2 / 12 + phi m_p (x_p - x_c)^2`` about it, and the
  axles lie at ``a1 + x_c`` ahead of and ``a2 - x_c`` behind it (the wheelbase is the same).

``load = 1`` gives back the parameters exactly; the unsprung masses, springs, tyres and dampers
do not change with the load. An air spring is re-levelled for its new axle load
(:mod:`halftruck_phys.air_spring`); a steel spring is the same spring, sinking less.
"""

from __future__ import annotations

#: The parameters the load case changes.
LOADED_NAMES = ("m_s", "I_s", "a1", "a2")


def tare_body(p: dict) -> tuple[float, float, float]:
    """``(m_e, x_e, I_e)`` of the tare body [kg, m, kg m^2]."""
    m_s, m_p, x_p = float(p["m_s"]), float(p["payload"]), float(p["payload_x"])
    m_e = m_s - m_p
    x_e = -m_p * x_p / m_e if m_e > 0.0 else 0.0
    i_p = m_p * float(p["payload_length"]) ** 2 / 12.0
    i_e = float(p["I_s"]) - i_p - m_p * x_p * x_p - m_e * x_e * x_e
    return m_e, x_e, i_e


def load_case_problems(p: dict) -> list[str]:
    """Why the payload does not fit the laden body (empty when it does)."""
    m_e, x_e, i_e = tare_body(p)
    if p["payload"] == 0.0:
        return []
    if not m_e > 0.0:
        return [f"payload = {p['payload']:g} kg must be below m_s = {p['m_s']:g} kg (the laden "
                f"sprung mass it is part of)"]
    if not i_e > 0.0:
        return [f"payload = {p['payload']:g} kg of length {p['payload_length']:g} m at "
                f"payload_x = {p['payload_x']:g} m has more pitch inertia about the laden CG "
                f"than I_s = {p['I_s']:g} kg.m2 (the tare body's would be {i_e:.4g}): shorten "
                f"it, move it towards the CG or lighten it"]
    if not -float(p["a1"]) < x_e < float(p["a2"]):
        return [f"payload_x = {p['payload_x']:g} m puts the tare body's CG {x_e:+.4g} m from "
                f"the laden one, outside the wheelbase (a1 = {p['a1']:g} m, a2 = "
                f"{p['a2']:g} m)"]
    return []


def loaded_vehicle(p: dict) -> dict[str, float]:
    """``m_s`` [kg], ``I_s`` [kg m^2], ``a1``, ``a2`` [m] of the body at load fraction
    ``p["load"]`` (see the module); the laden values themselves at ``load = 1`` or without
    payload."""
    phi = float(p.get("load", 1.0))
    if phi == 1.0:
        return {name: float(p[name]) for name in LOADED_NAMES}
    from .parameters import defaults  # the payload's defaults for a partial dict
    p = {**defaults(), **p}
    if p["payload"] == 0.0:
        return {name: float(p[name]) for name in LOADED_NAMES}
    m_e, x_e, i_e = tare_body(p)
    m_p, x_p = float(p["payload"]), float(p["payload_x"])
    m = m_e + phi * m_p
    x_c = (1.0 - phi) * m_e * x_e / m
    inertia = (i_e + m_e * (x_e - x_c) ** 2 + phi * m_p * float(p["payload_length"]) ** 2 / 12.0
               + phi * m_p * (x_p - x_c) ** 2)
    return {"m_s": m, "I_s": inertia, "a1": float(p["a1"]) + x_c, "a2": float(p["a2"]) - x_c}


def with_load(p: dict) -> dict:
    """``p`` with the load case's body (:func:`loaded_vehicle`) in place of the laden one and
    ``load = 1``: what the equations read. Applying it twice is applying it once."""
    return {**p, **loaded_vehicle(p), "load": 1.0}
