"""The reference's own air spring and load case, written apart from the FMU's.

The FMU (:mod:`halftruck_phys.air_spring`) carries the air moved between bellows and reservoir
as its state and finds each pressure from the polytropic law of its volume's density. Here the
two *pressures* are the states, each integrated from the energy balance of a polytropic
control volume (``p / rho^n`` constant for every parcel, so ``dp = n p drho / rho``)::

    dp_b/dt = n p_b / V_b (A_e(x) x' - mdot / rho_b),     dp_r/dt = n p_r mdot / (V_r rho_r),

``rho = rho_0 (p / p_0)^(1/n)``, ``mdot`` the flow from bellows to reservoir through the pipe,
from its pressure drop ``p_b - p_r = R_l mdot + R_t mdot |mdot|``, with the pipe's laws: the
Hagen-Poiseuille friction of laminar flow (volume flow ``pi d^4 dp / (128 mu L)``) and the
dynamic-pressure losses of the pipe's entry and exit (``K rho v^2 / 2``). The levelled state
comes from this module's own statics: the body's weight at the load case shared by the lever
rule, each spring at its design height with ``p_0 = p_atm + W_axle / A_0``.

The linearisation is derived here in the frequency domain from the same two balances (a 2 x 2
system per frequency), and for the state matrix with the reservoir pressure as the one state
(the bellows pressure then follows from the mass balance), not from the FMU's closed forms.
Only the physical constants (atmosphere, air, the pipe's loss coefficient) are shared data.
"""

from __future__ import annotations

import math

import numpy as np

from halftruck_phys.air_spring import MU_AIR, P_ATM, PIPE_LOSS, R_AIR, T_AIR
from halftruck_phys.parameters import SPRING_AIR


def reference_load_case(p: dict) -> dict:
    """``m_s, I_s, a1, a2`` of the body at ``p["load"]``: the tare body and the carried part
    of the payload as two rigid bodies on one line (rearward positive from the laden CG).

    Written as composition: the laden body is tare + full payload; a partial load takes
    ``(1 - load)`` of the payload away from the laden body at the payload's place."""
    load = float(p.get("load", 1.0))
    m_p = float(p.get("payload", 0.0))
    if load == 1.0 or m_p == 0.0:
        return {k: float(p[k]) for k in ("m_s", "I_s", "a1", "a2")}
    x_p, length = float(p["payload_x"]), float(p["payload_length"])
    removed = (1.0 - load) * m_p
    mass = float(p["m_s"]) - removed
    cg = -removed * x_p / mass  # the remaining body's centre (the removed part sat at x_p)
    # The laden body's inertia about the new CG, less the removed part's about the new CG.
    inertia_laden = float(p["I_s"]) + float(p["m_s"]) * cg**2
    inertia_removed = removed * length**2 / 12.0 + removed * (x_p - cg) ** 2
    return {"m_s": mass, "I_s": inertia_laden - inertia_removed,
            "a1": float(p["a1"]) + cg, "a2": float(p["a2"]) - cg}


def air_axles(p: dict) -> list[int]:
    """Indices (0 front, 1 rear) of the axles of ``p`` with air springs."""
    return [i for i, axle in enumerate("fr") if int(p.get(f"spring_{axle}", 0)) == SPRING_AIR]


class TravelEnd(RuntimeError):
    """The reference's air spring left its travel: the model has no bump or rebound stop."""


class ReferenceAirSpring:
    """One axle's air spring levelled for ``load`` [N] (see the module)."""

    def __init__(self, p: dict, axle: str, load: float):
        self.axle = {"f": "front", "r": "rear"}[axle]
        self.A0 = float(p[f"air_area_{axle}"])
        self.A1 = float(p[f"air_area_slope_{axle}"])
        self.V0 = float(p[f"air_volume_{axle}"])
        self.Vr = float(p[f"air_reservoir_{axle}"])
        diameter = float(p[f"air_pipe_diameter_{axle}"])
        length = float(p[f"air_pipe_length_{axle}"])
        self.n = float(p["air_n"])
        self.p0 = P_ATM + load / self.A0
        self.rho0 = self.p0 / (R_AIR * T_AIR)
        # Volume flow Q = pi d^4 dp / (128 mu L); mass flow rho0 Q.
        self.R_l = 128.0 * MU_AIR * length / (math.pi * diameter**4) / self.rho0
        # dp = K rho v^2 / 2 with v = mdot / (rho A).
        area = 0.25 * math.pi * diameter**2
        self.R_t = PIPE_LOSS / (2.0 * self.rho0 * area * area)
        #: Pressure states: the bellows', and the reservoir's when there is one.
        self.n_states = 2 if self.Vr > 0.0 else 1

    def area(self, x):
        return self.A0 + self.A1 * x

    def volume(self, x):
        return self.V0 - self.A0 * x - 0.5 * self.A1 * x * x

    def push(self, x, p_b):
        """Force [N] pushing body and axle apart at compression ``x`` and bellows pressure."""
        return (p_b - P_ATM) * self.area(x)

    def density(self, pressure):
        return self.rho0 * (pressure / self.p0) ** (1.0 / self.n)

    def flow(self, dp):
        """Mass flow [kg/s] bellows -> reservoir for the pressure drop ``dp`` [Pa]."""
        mag = np.abs(dp)
        # R_t m^2 + R_l m - |dp| = 0, the positive root (rationalised: no cancellation).
        m = 2.0 * mag / (self.R_l + np.sqrt(self.R_l**2 + 4.0 * self.R_t * mag))
        return np.sign(dp) * m

    def rates(self, x, x_dot, pressures):
        """Time derivatives of the pressure states at compression ``x`` [m], rate ``x_dot``."""
        p_b = pressures[0]
        self.check_travel(x, p_b)
        mdot = self.flow(p_b - pressures[1]) if self.n_states == 2 else 0.0
        dp_b = self.n * p_b / self.volume(x) * (self.area(x) * x_dot - mdot / self.density(p_b))
        if self.n_states == 1:
            return [dp_b]
        p_r = pressures[1]
        return [dp_b, self.n * p_r * mdot / (self.Vr * self.density(p_r))]

    def check_travel(self, x, p_b) -> None:
        """Raise :class:`TravelEnd` where compression ``x`` [m] and bellows pressure ``p_b``
        [Pa] lie beyond the bellows' travel: no volume or no effective area left (compressed
        through), or no gauge pressure (extended until the lobe would have to pull). The
        integration would otherwise go on through a state that is no spring."""
        if self.volume(x) <= 0.0 or self.area(x) <= 0.0:
            raise TravelEnd(f"the {self.axle} air spring is compressed {x:.4g} m, through its "
                            f"volume V0 = {self.V0:g} m3 (area {self.area(x):.4g} m2 left): "
                            f"the model has no bump stop; the road is too rough for it")
        if p_b <= P_ATM:
            raise TravelEnd(f"the {self.axle} air spring is extended {-x:.4g} m until its "
                            f"gauge pressure is {(p_b - P_ATM) / 1e5:.3g} bar: a rolling lobe "
                            f"cannot pull and the model has no rebound stop; the road is too "
                            f"rough for it")

    def rest_pressures(self, x) -> list:
        """The pressure states of the spring held at rest at compression ``x``: the levelled
        air shared by both volumes at one density."""
        rho = self.rho0 * (self.V0 + self.Vr) / (self.volume(x) + self.Vr)
        p = self.p0 * (rho / self.rho0) ** self.n
        return [p] * self.n_states

    def static_push(self, x):
        """Force [N] of the spring held at rest at compression ``x``."""
        return self.push(x, self.rest_pressures(x)[0])

    # -- linearisation ----------------------------------------------------------------------
    def complex_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """``d push / d x`` [N/m] for a harmonic compression at ``omega`` [rad/s], from the
        two balances linearised about the levelled state (a 2 x 2 solve per frequency)."""
        omega = np.asarray(omega, dtype=float)
        gauge = self.p0 - P_ATM
        if self.n_states == 1:
            return np.full(omega.shape, self.n * self.p0 * self.A0**2 / self.V0 + gauge
                           * self.A1, dtype=complex)
        g = 1.0 / (self.R_l * self.rho0)  # the pipe's volume flow per pressure drop
        cb = self.n * self.p0 / self.V0
        cr = self.n * self.p0 / self.Vr
        iw = 1j * omega
        # (iw + cb g) pb - cb g pr = cb A0 iw x ;  -cr g pb + (iw + cr g) pr = 0 ;  x = 1
        a11, a12, a21, a22 = iw + cb * g, -cb * g, -cr * g, iw + cr * g
        rhs = cb * self.A0 * iw
        det = a11 * a22 - a12 * a21
        p_b = rhs * a22 / det
        return self.A0 * p_b + gauge * self.A1

    def high_frequency_stiffness(self) -> float:
        """The stiffness with no time for flow (the bellows alone) [N/m]."""
        return self.n * self.p0 * self.A0**2 / self.V0 + (self.p0 - P_ATM) * self.A1

    def linear_rows(self):
        """The linearised reservoir (its pressure deviation ``P`` the one state): ``(b_x, b_P,
        r_x, r_P)`` with ``d push = b_x x + b_P P`` and ``P' = r_x x + r_P P`` (None without a
        reservoir: then ``d push = k_high x``). From the mass balance the bellows deviation is
        ``n p0 A0 x / V0 - (V_r / V0) P``."""
        if self.n_states == 1:
            return None
        gauge = self.p0 - P_ATM
        rate = self.n * self.p0 / (self.Vr * self.rho0 * self.R_l)
        pb_x, pb_P = self.n * self.p0 * self.A0 / self.V0, -self.Vr / self.V0
        return (self.A0 * pb_x + gauge * self.A1, self.A0 * pb_P, rate * pb_x, rate * (pb_P - 1))

    def rest_reservoir_deviation(self, x: float) -> float:
        """``P`` of the linearised spring held at rest at compression ``x``."""
        return self.n * self.p0 * self.A0 * x / (self.V0 + self.Vr)
