"""The air spring of one axle: a levelled bellows, optionally with a reservoir behind a pipe.

The standard model of a rolling-lobe air spring (e.g. Nieto et al., "An analytical model of
pneumatic suspensions based on an experimental characterization", J. Sound Vib. 313 (2008)
290-307: air spring, auxiliary tank and the pipe between them), per axle:

* **Force** ``F = (p_b - p_atm) A_e(x)`` pushing body and axle apart, ``p_b`` the absolute
  bellows pressure, ``x`` the compression from the design ride height [m] and the effective
  area ``A_e(x) = A_0 + A' x`` (``A'`` [m^2/m]: a piston whose profile widens as the lobe rolls
  down it has ``A' > 0``).
* **Bellows volume** ``V_b(x) = V_0 - int_0^x A_e = V_0 - A_0 x - A' x^2 / 2``.
* **Polytropic gas.** Every parcel of air follows ``p / rho^n = const`` (``n`` = 1 isothermal
  to 1.4 adiabatic), so each volume's pressure is ``p = p_0 (rho / rho_0)^n`` of its own mean
  density: the energy balance ``dp/dt = (n p / V) (mdot_in / rho - dV/dt)`` of a polytropic
  control volume, integrated.
* **Levelling.** At the static equilibrium the bellows stands at its design height and holds
  the air that carries the axle's share of the body weight: ``p_0 = p_atm + W / A_0``, the
  reservoir at the same pressure. Re-levelled at every load (a laden and an unladen truck have
  the same ride height and different pressures). Left out: the levelling valve's own dynamics
  (a slow valve with a dead band corrects the height over tens of seconds; within a run on a
  road the air mass is constant), the bellows' rubber hysteresis and heat exchange.
* **Reservoir and pipe.** With a reservoir of volume ``V_r`` the state is the air mass moved
  from the bellows into it, ``q`` [kg] (here as ``xi = q / m_b0``, the fraction of the levelled
  bellows mass). The pipe's pressure drop is the sum of a laminar and a turbulent part,

      p_b - p_r = R_lam mdot + R_turb mdot |mdot|,
      R_lam = 128 mu L / (pi d^4 rho_0)   (Hagen-Poiseuille friction over the pipe),
      R_turb = K / (2 rho_0 A_p^2),  A_p = pi d^2 / 4,  K = 1.5   (entry 0.5 and exit 1.0
      losses of a pipe between two vessels; Idelchik, Handbook of Hydraulic Resistance),

  with the density frozen at the levelled ``rho_0`` and the pipe's turbulent wall friction
  left out. Small flows are laminar, large ones turbulent: the spring is stiffer, and damps
  more, the larger the stroke at a given frequency.

**Linearised** about the levelled state (compression ``x``, moved mass ``q``), with ``R =
R_lam`` (the flow law's slope at zero flow), the dynamic stiffness is that of a standard
linear solid::

    K(w) = k_low + (k_high - k_low) i w tau / (1 + i w tau),
    k_high = n p_0 A_0^2 / V_0 + (p_0 - p_atm) A'          (the pipe shut: the bellows alone)
    k_low  = n p_0 A_0^2 / (V_0 + V_r) + (p_0 - p_atm) A'  (the pipe open: one volume)
    tau    = R rho_0 V_0 V_r / (n p_0 (V_0 + V_r))

This module holds that one home: the constants, the levelled state, the kernel's coefficient
block, the static curves and the closed forms. Pure Python.
"""

from __future__ import annotations

import math

#: Atmospheric pressure [Pa] (ISO 2533 standard atmosphere at sea level).
P_ATM = 101325.0
#: Air temperature at levelling [K] (20 degC).
T_AIR = 293.15
#: Specific gas constant of dry air [J/(kg K)].
R_AIR = 287.05
#: Dynamic viscosity of air at 20 degC [Pa s].
MU_AIR = 1.81e-5
#: Loss coefficient of the pipe's ends: entry 0.5 plus exit 1.0 (Idelchik).
PIPE_LOSS = 1.5
#: The flow law is integrated explicitly (RK4): its fastest (laminar) time constant must be
#: at least this many solver steps (RK4 is stable to 2.8, accurate from about 2).
MIN_STEPS_PER_TAU = 2.0

#: Largest levelled gauge pressure [Pa] a truck's air system can fill a bellows to: the
#: compressor's governor cuts out at about 10 bar on most commercial vehicles and at 12.5 bar
#: on the high-pressure systems, and the levelling valve fills the bellows from those
#: reservoirs, never above them. A design levelled above it cannot be built on any truck (the
#: optimiser's design constraint, 8 bar within the bellows' working pressure, is stricter).
MAX_LEVELLED_GAUGE = 12.5e5

#: Layout of one axle's block in the kernel's parameter vector (see :func:`coefficients`).
(A_FLAG, A_AREA, A_SLOPE, A_VOLUME, A_P0, A_N, A_VRATIO, A_LAM, A_TURB, A_F0) = range(10)
AIR_SIZE = 10

#: The per-axle parameters of an air spring, by axle suffix: (area, slope, volume, reservoir,
#: pipe diameter, pipe length).
AXLE_NAMES = {axle: (f"air_area_{axle}", f"air_area_slope_{axle}", f"air_volume_{axle}",
                     f"air_reservoir_{axle}", f"air_pipe_diameter_{axle}",
                     f"air_pipe_length_{axle}") for axle in ("f", "r")}


class AirSpring:
    """One axle's air spring, levelled to carry ``load`` [N] at its design height.

    Parameters
    ----------
    area : float
        Effective area ``A_0`` at the design height [m^2].
    slope : float
        ``dA_e/dx`` per compression [m^2/m].
    volume : float
        Bellows volume ``V_0`` at the design height [m^3].
    reservoir : float
        Reservoir volume ``V_r`` [m^3]; 0: none.
    pipe_diameter, pipe_length : float
        The pipe between bellows and reservoir [m].
    n : float
        Polytropic exponent [1].
    load : float
        Static force the spring carries [N] (the axle's share of the body weight).
    """

    def __init__(self, area, slope, volume, reservoir, pipe_diameter, pipe_length, n, load):
        self.area, self.slope, self.volume = float(area), float(slope), float(volume)
        self.reservoir = float(reservoir)
        self.pipe_diameter, self.pipe_length = float(pipe_diameter), float(pipe_length)
        self.n = float(n)
        self.load = float(load)
        #: Levelled absolute pressure [Pa] and density [kg/m^3].
        self.p0 = P_ATM + self.load / self.area
        self.rho0 = self.p0 / (R_AIR * T_AIR)
        pipe_area = math.pi * self.pipe_diameter**2 / 4.0
        #: Laminar [Pa/(kg/s)] and turbulent [Pa/(kg/s)^2] resistances of the pipe.
        self.r_lam = 128.0 * MU_AIR * self.pipe_length / (math.pi * self.pipe_diameter**4
                                                          * self.rho0)
        self.r_turb = PIPE_LOSS / (2.0 * self.rho0 * pipe_area**2)

    # -- closed forms of the linearisation ---------------------------------------------------
    @property
    def gauge_pressure(self) -> float:
        """Levelled gauge pressure ``p_0 - p_atm`` [Pa]."""
        return self.p0 - P_ATM

    def stiffness_high(self) -> float:
        """Tangent stiffness with the pipe shut (the bellows alone) [N/m]."""
        return self.n * self.p0 * self.area**2 / self.volume + self.gauge_pressure * self.slope

    def stiffness_low(self) -> float:
        """Tangent stiffness with bellows and reservoir as one volume [N/m] (quasi-static)."""
        return (self.n * self.p0 * self.area**2 / (self.volume + self.reservoir)
                + self.gauge_pressure * self.slope)

    def time_constant(self) -> float:
        """``tau`` [s] of the linearised (laminar) flow between the volumes; 0 without a
        reservoir."""
        if self.reservoir == 0.0:
            return 0.0
        return (self.r_lam * self.rho0 * self.volume * self.reservoir
                / (self.n * self.p0 * (self.volume + self.reservoir)))

    def dynamic_stiffness(self, omega: float) -> complex:
        """The linearised complex stiffness ``K(omega)`` [N/m] at ``omega`` [rad/s]."""
        k_low, k_high = self.stiffness_low(), self.stiffness_high()
        if self.reservoir == 0.0:
            return complex(k_high)
        iwt = 1j * omega * self.time_constant()
        return k_low + (k_high - k_low) * iwt / (1.0 + iwt)

    # -- the nonlinear spring ----------------------------------------------------------------
    def bellows_volume(self, x: float) -> float:
        """``V_b`` [m^3] at compression ``x`` [m]."""
        return self.volume - self.area * x - 0.5 * self.slope * x * x

    def effective_area(self, x: float) -> float:
        """``A_e`` [m^2] at compression ``x`` [m]."""
        return self.area + self.slope * x

    def compression_stroke(self) -> float:
        """Compression [m] from the design height at which the bellows' travel ends: its volume
        ``V_0 - A_0 x - A' x^2 / 2`` is exhausted or, first, its effective area ``A_0 + A' x``
        vanishes (a narrowing piston, ``A' < 0``: while ``A_e > 0`` the volume falls, so the
        first of the two ends it); inf if neither happens."""
        ends = []
        if self.slope < 0.0:
            ends.append(-self.area / self.slope)
        disc = self.area * self.area + 2.0 * self.slope * self.volume
        if disc >= 0.0:
            # The smaller positive root of A' x^2 / 2 + A_0 x - V_0 = 0 in the form without
            # cancellation (V_0 / A_0 at A' = 0).
            ends.append(2.0 * self.volume / (self.area + math.sqrt(disc)))
        return min(ends) if ends else math.inf

    def extension_stroke(self, xi: float = 0.0) -> float:
        """Extension [m] from the design height at which the bellows' gauge pressure falls to
        zero with the fraction ``1 - xi`` of its levelled air in it (0: levelled, the pipe shut;
        a rolling lobe cannot pull, beyond it the model is no spring), or, first, at which a
        widening piston's effective area vanishes."""
        # p_0 ((1 - xi) V_0 / V_b)^n = p_atm: the bellows volume at zero gauge pressure.
        v_atm = (1.0 - xi) * self.volume * (self.p0 / P_ATM) ** (1.0 / self.n)
        grow = v_atm - self.volume  # V_b - V_0 = A_0 e - A' e^2 / 2 at extension e
        ends = [] if self.slope <= 0.0 else [self.area / self.slope]
        disc = self.area * self.area - 2.0 * self.slope * grow
        if disc >= 0.0:
            ends.append(2.0 * grow / (self.area + math.sqrt(disc)))
        return min(ends) if ends else math.inf

    def static_force(self, x: float) -> float:
        """Force [N] at compression ``x`` [m] held long enough for the two volumes to share
        one pressure (the quasi-static curve; the levelled air mass)."""
        v = self.bellows_volume(x)
        if v <= 0.0:
            raise ValueError(f"compression {x:g} m leaves the bellows no volume")
        p = self.p0 * ((self.volume + self.reservoir) / (v + self.reservoir)) ** self.n
        return (p - P_ATM) * self.effective_area(x)

    def static_compression(self, force: float) -> float:
        """Compression [m] of the quasi-static curve carrying ``force`` [N] (Newton on the
        monotone curve, from the levelled point)."""
        x = 0.0
        for _ in range(100):
            f = self.static_force(x) - force
            h = 1e-7
            slope = (self.static_force(x + h) - self.static_force(x - h)) / (2 * h)
            step = f / slope
            x -= step
            if abs(step) < 1e-14:
                break
        return x

    def shared_pressure_state(self, x: float) -> float:
        """``xi`` (air mass moved into the reservoir over the levelled bellows mass) at which
        the bellows at compression ``x`` and the reservoir share one pressure: the state of a
        spring held there at rest. 0 without a reservoir."""
        if self.reservoir == 0.0:
            return 0.0
        v = self.bellows_volume(x)
        # Equal densities: (1 - xi) V_0 / V_b = (V_r + xi V_0) / V_r.
        return self.reservoir * (self.volume - v) / (self.volume * (self.reservoir + v))

    def coefficients(self) -> list[float]:
        """The kernel's block (:data:`AIR_SIZE` entries, :data:`A_FLAG` ...): the flow law in
        the state ``xi``, ``p_b - p_r = a xi' + b xi' |xi'|`` with ``a = R_lam m_b0`` and ``b =
        R_turb m_b0^2``, ``m_b0 = rho_0 V_0``; the reservoir as ``V_0 / V_r`` (0: none)."""
        m_b0 = self.rho0 * self.volume
        ratio = self.volume / self.reservoir if self.reservoir > 0.0 else 0.0
        return [1.0, self.area, self.slope, self.volume, self.p0, self.n, ratio,
                self.r_lam * m_b0, self.r_turb * m_b0 * m_b0, (self.p0 - P_ATM) * self.area]


def axle_spring(p: dict, axle: str, load: float) -> AirSpring:
    """The :class:`AirSpring` of axle ``axle`` (``"f"`` or ``"r"``) of parameters ``p``,
    levelled for ``load`` [N]."""
    area, slope, volume, reservoir, diameter, length = (float(p[n]) for n in AXLE_NAMES[axle])
    return AirSpring(area, slope, volume, reservoir, diameter, length, float(p["air_n"]), load)


def flow_problems(spring: AirSpring, axle: str, solver_step: float) -> list[str]:
    """Why the flow law cannot be integrated at ``solver_step`` [s] (empty when it can)."""
    tau = spring.time_constant()
    if spring.reservoir == 0.0 or tau >= MIN_STEPS_PER_TAU * solver_step:
        return []
    return [f"air_pipe_diameter_{axle} = {spring.pipe_diameter:g} m with air_pipe_length_"
            f"{axle} = {spring.pipe_length:g} m lets the air between bellows and reservoir "
            f"settle in {tau:.3g} s, under {MIN_STEPS_PER_TAU:g} solver steps ({solver_step:g} "
            f"s): the flow is too stiff to integrate; narrow or lengthen the pipe, shorten "
            f"solver_step, or count the reservoir in air_volume_{axle} (an open pipe is one "
            f"volume)"]


def spring_problems(spring: AirSpring, axle: str, case: str) -> list[str]:
    """Why the levelled air spring of axle ``axle`` (``"f"``, ``"r"``) at load case ``case``
    (words for the message) is no spring a truck can have (empty when it is one).

    * Its quasi-static stiffness :meth:`AirSpring.stiffness_low` must be positive: a spring
      that pushes harder as it extends, or gives way as it is compressed, has no stable static
      equilibrium at its design height (and ``stiffness_high`` >= ``stiffness_low``).
    * Its levelled gauge pressure ``W / A_0`` must be at most :data:`MAX_LEVELLED_GAUGE`.
    """
    area, slope, volume, reservoir = AXLE_NAMES[axle][:4]
    problems = []
    k_low = spring.stiffness_low()
    if not k_low > 0.0:
        gauge = spring.gauge_pressure
        # k_low > 0 <=> A' > -n p0 A0^2 / ((V0 + Vr) (p0 - p_atm)).
        least = -spring.n * spring.p0 * spring.area**2 / ((spring.volume + spring.reservoir)
                                                           * gauge)
        problems.append(
            f"{slope} = {spring.slope:g} m2/m with {area} = {spring.area:g} m2, {volume} = "
            f"{spring.volume:g} m3 and {reservoir} = {spring.reservoir:g} m3 gives the "
            f"levelled air spring ({case}) a quasi-static stiffness n p0 A0^2 / (V0 + Vr) + "
            f"(p0 - p_atm) A' = {k_low / 1e3:.4g} kN/m <= 0: it has no stable static "
            f"equilibrium; need {slope} > {least:.4g} m2/m (or a smaller volume)")
    gauge = spring.gauge_pressure
    if not gauge <= MAX_LEVELLED_GAUGE:
        problems.append(
            f"{area} = {spring.area:g} m2 must carry {spring.load / 1e3:.4g} kN ({case}) at a "
            f"levelled gauge pressure of {gauge / 1e5:.4g} bar, above the "
            f"{MAX_LEVELLED_GAUGE / 1e5:g} bar a truck's air system can fill a bellows to; need "
            f"{area} >= {spring.load / MAX_LEVELLED_GAUGE:.4g} m2")
    return problems


def travel_end_reason(spring: AirSpring, axle: str, time: float, deflection: float,
                      xi: float) -> str:
    """The reason a run stops where axle ``axle``'s bellows leaves its travel at ``time`` [s],
    at ``deflection`` [m] (extension positive) with moved air ``xi`` [1]: which end, the
    deflection and the stroke there, and that the model has no stops (the cause is the road
    and the suspension, not the solver step)."""
    where = {"f": "front", "r": "rear"}[axle]
    if deflection < 0.0:
        end = (f"compression {-deflection:.4g} m against its stroke of "
               f"{spring.compression_stroke():.4g} m (where the bellows' volume is exhausted "
               f"or its effective area vanishes)")
        stop = "bump stop"
    else:
        end = (f"extension {deflection:.4g} m against its stroke of "
               f"{spring.extension_stroke(xi):.4g} m (where its gauge pressure falls to zero: "
               f"a rolling lobe cannot pull)")
        stop = "rebound stop"
    return (f"the {where} air spring reached the end of its travel at t = {time:.6g} s: {end}; "
            f"the model has no {stop}, so the run stops: the road is too rough for this "
            f"suspension (a longer stroke, a stiffer spring, more damping, a smoother road or "
            f"a lower speed)")
