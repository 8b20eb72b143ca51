"""Exact stationary figures of any linear vehicle on an ISO 8608 road, one delay per axle.

The vehicle's linearised equations in absolute coordinates with the hitches as constraints
(:class:`halftruck.model.vehicle_reference.VehicleReference`, the independent formulation, not
the physics' assembly), projected on the constraints' null space ``N``:

    N^T (-w^2 M + i w C + K) N eta(w) = N^T sum_i (k_t,i + i w c_t,i) e_i exp(-i w tau_i) Y(w)

with ``tau_i = d_i / V`` the delay of axle ``i``, ``d_i`` its distance behind the first axle
(every axle runs in the first one's track) and ``Y`` the road under the first axle. Each
output's variance is ``int |H(2 pi n V)|^2 Gd(n) dn`` over the ISO band, on the grid of
:mod:`halftruck.model.spectral` (``band_grid``: Simpson, 2000 points a decade). The outputs per
axle: the dynamic wheel load ``F_w = k_t (z_u - r) + c_t (z_u' - r')`` (DLC = sigma / W with
``W`` the static wheel load), its road-stress factor ``1 + 6 DLC^2 + 3 DLC^4`` (the mean of
``(P / W)^4`` for a Gaussian load), the time a linear tyre would pull ``Q(1 / DLC)`` and the
suspension travel; at the driver's seat the vertical acceleration and its ISO 2631-1
Wk-weighted value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import simpson
from scipy.linalg import null_space
from scipy.special import ndtr

from halftruck_phys.vehicle import Vehicle

from halftruck.model.spectral import band_grid, batched_solve, wk_response
from halftruck.model.vehicle_reference import VehicleReference
from halftruck.records.serial import jsonable


@dataclass(frozen=True)
class VehicleSpectralResult:
    """The exact stationary figures of a linear vehicle (see the module).

    Attributes
    ----------
    vehicle : str
        Its name.
    load : float
        The load fraction.
    speed_m_s : float
        Its speed [m/s].
    axles : tuple of str
        The axles, in the order of the per-axle lists.
    dlc, road_stress, pull_fraction, travel_rms_m : tuple of float
        Per axle [1, 1, 1, m].
    wheel_loads_n : tuple of float
        Per axle, the static wheel load [N].
    ride_rms, ride_rms_w : float
        The seat's vertical acceleration and its Wk-weighted value, r.m.s. [m/s^2].
    bandwidth : dict
        Output name -> its equivalent bandwidth [cycle/m]: a run of length L estimates its
        variance to a relative standard deviation 1 / sqrt(B_e L).
    """

    vehicle: str
    load: float
    speed_m_s: float
    axles: tuple
    dlc: tuple
    road_stress: tuple
    pull_fraction: tuple
    travel_rms_m: tuple
    wheel_loads_n: tuple
    ride_rms: float
    ride_rms_w: float
    bandwidth: dict = field(default_factory=dict)

    def relative_std_error(self, name: str, length_m: float) -> float:
        """Relative standard deviation of output ``name``'s r.m.s. estimated over ``length_m``
        of road: half that of its variance, ``1 / (2 sqrt(B_e L))``."""
        return 0.5 / math.sqrt(self.bandwidth[name] * length_m)

    def to_dict(self) -> dict:
        return jsonable(self.__dict__)


def vehicle_frequency_response(v: Vehicle, load: float, omega: np.ndarray, speed: float,
                               reference: VehicleReference | None = None,
                               statics=None) -> dict:
    """Complex responses per unit road height under the first axle at ``omega`` [rad/s].

    Returns
    -------
    dict
        ``F_w``, ``travel`` (N x axles) [N/m, m/m] and ``a_seat``, ``a_w`` (N) [1/s^2].
    """
    ref = reference or VehicleReference(v, load)
    m, c, k = ref.matrices(statics)
    basis = null_space(ref.hitch_rows) if len(ref.hitch_rows) else np.eye(ref.n)
    mr, cr, kr = (basis.T @ x @ basis for x in (m, c, k))
    omega = np.asarray(omega, dtype=float)
    delays = np.array(v.axle_positions()) / speed
    road = np.exp(-1j * omega[:, None] * delays[None, :])  # (N, axles)
    kt = np.array([a.tyre_stiffness for a in v.axles])
    ct = np.array([a.tyre_damping for a in v.axles])
    tyre = kt[None, :] + 1j * omega[:, None] * ct[None, :]
    force = (tyre * road) @ ref.axle_dof  # (N, n): each tyre pushes its axle's coordinate
    system = (-(omega**2)[:, None, None] * mr + 1j * omega[:, None, None] * cr + kr)
    q = batched_solve(system, force @ basis) @ basis.T  # back to absolute coordinates
    z_u = q @ ref.axle_dof.T
    seat = ref.seat_row()
    a_seat = -(omega**2) * (q @ seat)
    return {"F_w": tyre * (z_u - road), "travel": q @ ref.ext.T, "a_seat": a_seat,
            "a_w": wk_response(omega / (2.0 * np.pi)) * a_seat}


def vehicle_spectral_figures(v: Vehicle, road: dict, speed: float, load: float = 1.0
                             ) -> VehicleSpectralResult:
    """The exact stationary figures of linear vehicle ``v`` at ``speed`` [m/s] and load
    fraction ``load`` on the ISO 8608 road ``road`` (the parameter table's road fields:
    ``iso_class`` or ``road_gd_n0``, ``road_waviness``, ``road_n_min``, ``road_n_max``)."""
    for a in v.axles:
        if a.suspension.spring == "steel" and a.suspension.k3 != 0.0:
            raise ValueError(f"axle {a.name!r} has a cubic spring (k3 = "
                             f"{a.suspension.k3:g}): exact spectral figures need a linear "
                             f"vehicle")
    ref = VehicleReference(v, load)
    statics = ref.statics()
    n, gd = band_grid(road)
    h = vehicle_frequency_response(v, load, 2.0 * np.pi * n * speed, speed, ref, statics)

    def variance_and_bandwidth(transfer):
        psd = np.abs(transfer) ** 2 * gd
        var = float(simpson(psd, x=n))
        return var, (var**2 / float(simpson(psd**2, x=n)) if var > 0 else math.inf)

    sig_w, sig_t, bandwidth = [], [], {}
    for i, a in enumerate(v.axles):
        var, bandwidth[f"F_w {a.name}"] = variance_and_bandwidth(h["F_w"][:, i])
        sig_w.append(math.sqrt(var))
        var, bandwidth[f"travel {a.name}"] = variance_and_bandwidth(h["travel"][:, i])
        sig_t.append(math.sqrt(var))
    var_s, bandwidth["a_seat"] = variance_and_bandwidth(h["a_seat"])
    var_w, bandwidth["a_w"] = variance_and_bandwidth(h["a_w"])
    wheel = tuple(float(w) for w in statics.wheel_loads)
    dlc = tuple(s / w for s, w in zip(sig_w, wheel))
    return VehicleSpectralResult(
        vehicle=v.name, load=load, speed_m_s=speed, axles=tuple(a.name for a in v.axles),
        dlc=dlc, road_stress=tuple(1.0 + 6.0 * d**2 + 3.0 * d**4 for d in dlc),
        pull_fraction=tuple(float(ndtr(-1.0 / d)) if d > 0 else 0.0 for d in dlc),
        travel_rms_m=tuple(sig_t), wheel_loads_n=wheel, ride_rms=math.sqrt(var_s),
        ride_rms_w=math.sqrt(var_w), bandwidth=bandwidth)
