"""Exact stationary figures of a linear design on an ISO 8608 road, by its transfer matrix.

For a linear suspension (``k2 = k4 = 0``) the half truck is a linear time-invariant system, so
its response to a stationary Gaussian road is stationary and Gaussian, and every second-order
figure follows from the frequency response and the road's PSD without simulating:

    (-w^2 M + i w C + K) Q(w) = (K_t + i w C_t) [1, exp(-i w tau)]' Y(w),   tau = (a1 + a2) / V

with ``M, K, C`` the matrices of the independent reference (:mod:`halftruck.model.reference`: the
study's eqs. 1-7 in matrix form, not the FMU's kernel), ``K_t, C_t`` the tyres' parts of them,
``Y`` the road under the front wheel and the rear wheel seeing it ``tau`` later. The road's
temporal PSD at ``f = n V`` is ``Gd(n) / V`` (ISO 8608, one-sided), so each output ``x`` with
transfer ``H_x`` has the variance

    sigma_x^2 = int_{n_min}^{n_max} |H_x(2 pi n V)|^2 Gd(n) dn

evaluated by composite Simpson on a geometric grid fine enough to resolve every resonance
(:data:`POINTS_PER_DECADE`; a grid four times as fine changes no figure by more than 1e-9,
tested).
The outputs: the dynamic wheel loads ``F_w = k_t (y_u - y_r) + c_t (y_u' - y_r')`` (DLC =
sigma / W), the tyre spring forces (``road_damage = 3 (sigma_tf^4 + rho sigma_tr^4)``, the mean
fourth power of a Gaussian), the road-stress factor ``1 + 6 DLC^2 + 3 DLC^4`` (the mean fourth
power of ``P / W = 1 - F_w / W``), the CG acceleration (``ride_rms``), its ISO 2631-1
Wk-weighted form (Wk from the standard's transfer functions, :func:`reference.wk_sections_tf`,
applied in the frequency domain) and the suspension travel. The time a linear tyre would pull
on the road, ``P(F_w > W) = Q(1 / DLC)``, says how far the linear answer is from a tyre that
lifts off.

A run of length ``L`` [m] estimates a variance with the relative standard deviation
``1 / sqrt(B_e L)`` for a Gaussian process, ``B_e = (int S dn)^2 / int S^2 dn`` the output's
equivalent bandwidth in cycle/m (:attr:`SpectralResult.relative_std_error`): how far one
simulated realisation may be from these exact figures.
"""

from __future__ import annotations

import functools
import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import simpson
from scipy.special import ndtr

from halftruck_phys.parameters import ISO_N0, ROAD_ISO, defaults, iso_gd_n0
from halftruck_phys.statics import has_air, is_air

from halftruck.core.errors import HalftruckError
from halftruck.model.reference import ReferenceModel, wk_sections_tf
from halftruck.records.serial import jsonable

#: Frequency points per decade of the band: a resonance of 1 % damping spans 17 of them, and
#: Simpson's rule is then converged to 1e-12 (a grid 4 times finer agrees to that, tested).
POINTS_PER_DECADE = 2000
#: The figures, in order: name -> (unit, what).
FIGURES = {
    "dlc_f": ("1", "front dynamic load coefficient std(F_wf) / W_f"),
    "dlc_r": ("1", "rear dynamic load coefficient std(F_wr) / W_r"),
    "road_stress_f": ("1", "front fourth-power road-stress factor 1 + 6 DLC^2 + 3 DLC^4"),
    "road_stress_r": ("1", "rear fourth-power road-stress factor"),
    "road_damage": ("N4", "mean F_tf^4 + rho F_tr^4 of the Gaussian tyre spring forces"),
    "ride_rms": ("m/s2", "r.m.s. CG acceleration a_s"),
    "ride_rms_w": ("m/s2", "ISO 2631-1 Wk-weighted r.m.s. a_w"),
    "travel_rms_f": ("m", "r.m.s. front suspension travel"),
    "travel_rms_r": ("m", "r.m.s. rear suspension travel"),
    "pull_fraction_f": ("1", "fraction of time a linear front tyre would pull on the road, "
                             "Q(1 / DLC)"),
    "pull_fraction_r": ("1", "the same, rear"),
}
#: Figures that are a standard deviation (their statistical error is half a variance's).
_STD_FIGURES = ("dlc_f", "dlc_r", "ride_rms", "ride_rms_w", "travel_rms_f", "travel_rms_r")


class SpectralError(HalftruckError, ValueError):
    """A design or road the spectral method cannot take; the message names the field."""


@dataclass
class SpectralResult:
    """Exact stationary figures of one linear design on one ISO 8608 road at one speed.

    Attributes
    ----------
    params : dict
        Every parameter [SI].
    figures : dict
        :data:`FIGURES` name -> value (units there).
    sigma : dict
        Standard deviations of the underlying Gaussian signals: F_wf, F_wr, F_tf, F_tr [N],
        a_s, a_w [m/s^2], defl_f, defl_r [m].
    bandwidth : dict
        Equivalent bandwidth ``B_e`` [cycle/m] of each signal of ``sigma``.
    band : tuple of float
        The road band [cycle/m].
    """

    params: dict
    figures: dict
    sigma: dict
    bandwidth: dict
    band: tuple
    points: int = 0
    notes: list = field(default_factory=list)

    def relative_std_error(self, name: str, length_m: float) -> float:
        """Relative standard deviation of figure ``name`` estimated from one Gaussian
        realisation of ``length_m`` metres (a variance: ``1 / sqrt(B_e L)``; a standard
        deviation half that)."""
        signal = {"dlc_f": "F_wf", "dlc_r": "F_wr", "ride_rms": "a_s", "ride_rms_w": "a_w",
                  "travel_rms_f": "defl_f", "travel_rms_r": "defl_r"}[name]
        var_error = 1.0 / math.sqrt(self.bandwidth[signal] * length_m)
        return 0.5 * var_error if name in _STD_FIGURES else var_error

    def to_dict(self) -> dict:
        return jsonable({"params": self.params, "figures": self.figures, "sigma": self.sigma,
                         "equivalent_bandwidth_per_m": self.bandwidth, "band": self.band,
                         "points": self.points, "notes": self.notes})


def check_linear(params: dict) -> dict:
    """Every parameter of ``params`` over the defaults, refused unless the spectral method
    applies: a linear suspension on an ISO 8608 road."""
    p = {**defaults(), **params}
    for name, axle in (("k2", "f"), ("k4", "r")):
        if p[name] != 0.0 and not is_air(p, axle):
            raise SpectralError(f"{name} = {p[name]:g} N/m^3: exact spectral figures need a "
                                f"linear suspension (k2 = k4 = 0)")
    if p["road"] != ROAD_ISO:
        raise SpectralError(f"road = {p['road']}: exact spectral figures need an ISO 8608 road "
                            f"(road = {ROAD_ISO}, e.g. --road iso:C)")
    if not p["road_n_min"] < p["road_n_max"]:
        raise SpectralError(f"road_n_min = {p['road_n_min']:g} must be below road_n_max = "
                            f"{p['road_n_max']:g} cycle/m")
    return p


def wk_response(f_hz: np.ndarray) -> np.ndarray:
    """Complex ISO 2631-1 Wk at frequencies ``f_hz`` from the standard's four sections."""
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    h = np.ones_like(s)
    for num, den in wk_sections_tf():
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return h


def frequency_response(params: dict, omega: np.ndarray, model: ReferenceModel | None = None
                       ) -> dict:
    """Complex responses per unit road height under the front wheel at angular frequencies
    ``omega`` [rad/s], the rear wheel seeing the road ``(a1 + a2) / V`` later.

    Returns
    -------
    dict
        ``F_wf``, ``F_wr``, ``F_tf``, ``F_tr`` [N/m], ``a_s``, ``a_w`` [1/s^2], ``defl_f``,
        ``defl_r`` and ``y_s``, ``theta``, ``y_uf``, ``y_ur`` [m/m, rad/m]: arrays like
        ``omega``; the signal is ``Im(H y_r e^(i w t))`` for a road ``y_r sin(w t)``.
        ``model``: the :class:`ReferenceModel` of ``params`` when the caller has it.
    """
    p = {**defaults(), **params}
    omega = np.asarray(omega, dtype=float)
    rm = model or ReferenceModel({**p, "gravity": has_air(p)})
    tau = (p["a1"] + p["a2"]) / p["V"]
    road, weighting = _road_and_weighting(omega, tau)  # (N, 2), (N,)
    tyre = rm.k_tyre + 1j * omega[:, None] * rm.c_tyre  # (N, 2)
    system = (-(omega**2)[:, None, None] * rm.M + 1j * omega[:, None, None] * rm.C + rm.K
              + rm.air_stiffness(omega))
    force = np.zeros((omega.size, 4), dtype=complex)
    force[:, 2:4] = tyre * road
    q = batched_solve(system, force)  # (N, 4)
    a_s = -(omega**2) * q[:, 0]
    return {
        "F_wf": tyre[:, 0] * (q[:, 2] - road[:, 0]),
        "F_wr": tyre[:, 1] * (q[:, 3] - road[:, 1]),
        "F_tf": rm.k_tyre[0] * (q[:, 2] - road[:, 0]),
        "F_tr": rm.k_tyre[1] * (q[:, 3] - road[:, 1]),
        "a_s": a_s,
        "a_w": weighting * a_s,
        "defl_f": q @ rm.G[0],
        "defl_r": q @ rm.G[1],
        "y_s": q[:, 0], "theta": q[:, 1], "y_uf": q[:, 2], "y_ur": q[:, 3],
    }


#: Frequency grids whose road terms :func:`_road_and_weighting` keeps (per process).
_GRID_TERMS_SIZE = 16
_grid_terms: OrderedDict = OrderedDict()


def _road_and_weighting(omega: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """The road under both wheels per unit front elevation, ``[1, exp(-i w tau)]`` (N, 2), and
    Wk at ``omega`` [rad/s]. A study's designs share the grid, the speed and the wheelbase, so
    these are kept for a few grids (read-only arrays; the same numbers as computed afresh)."""
    key = (omega.tobytes(), float(tau))
    hit = _grid_terms.get(key)
    if hit is None:
        road = np.stack([np.ones_like(omega), np.exp(-1j * omega * tau)], axis=-1)
        weighting = wk_response(omega / (2.0 * np.pi))
        road.flags.writeable = weighting.flags.writeable = False
        hit = _grid_terms[key] = (road, weighting)
        while len(_grid_terms) > _GRID_TERMS_SIZE:
            _grid_terms.popitem(last=False)
    else:
        _grid_terms.move_to_end(key)
    return hit


def batched_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x`` with ``a[k] x[k] = b[k]`` for every ``k`` (``a`` of shape (N, n, n), ``b`` (N, n)):
    Gaussian elimination with partial pivoting, each step one array operation over all N
    systems. For the small systems here (n = 4, thousands of frequencies) it is several
    times faster than ``numpy.linalg.solve``, which calls LAPACK once per system."""
    a = np.array(a, dtype=complex)
    b = np.array(b, dtype=complex)
    n_sys, n = b.shape
    rows = np.arange(n_sys)
    for col in range(n):
        piv = col + np.argmax(np.abs(a[:, col:, col]), axis=1)
        swap = piv != col
        if swap.any():
            idx = rows[swap]
            a[idx, col], a[idx, piv[swap]] = a[idx, piv[swap]].copy(), a[idx, col].copy()
            b[idx, col], b[idx, piv[swap]] = b[idx, piv[swap]].copy(), b[idx, col].copy()
        factor = a[:, col + 1:, col] / a[:, col, col][:, None]
        a[:, col + 1:, col:] -= factor[:, :, None] * a[:, col, col:][:, None, :]
        b[:, col + 1:] -= factor * b[:, col][:, None]
    x = np.empty_like(b)
    for row in range(n - 1, -1, -1):
        x[:, row] = (b[:, row] - np.einsum("kj,kj->k", a[:, row, row + 1:], x[:, row + 1:])
                     ) / a[:, row, row]
    return x


#: The signals whose standard deviations :func:`spectral_figures` reports.
SIGNALS = ("F_wf", "F_wr", "F_tf", "F_tr", "a_s", "a_w", "defl_f", "defl_r")


def spectral_figures(params: dict, points_per_decade: int = POINTS_PER_DECADE
                     ) -> SpectralResult:
    """The exact stationary figures of a linear design on its ISO 8608 road (see the module).

    Parameters
    ----------
    params : dict
        Parameters over the defaults; ``k2 = k4 = 0`` and ``road = 4`` (ISO 8608: class or
        ``road_gd_n0``, ``road_waviness``, band ``road_n_min`` .. ``road_n_max``, speed ``V``).
        The mode does not matter: a linear suspension's motion about its equilibrium is the
        same with gravity and without.
    points_per_decade : int
        Frequency grid density.

    Raises
    ------
    SpectralError
        For a nonlinear suspension or another road.
    """
    p = check_linear(params)
    rm = reference_model({**p, "gravity": has_air(p)})
    check_damped(rm, points_per_decade)
    return _figures(p, rm, points_per_decade)


#: Least damping ratio of a mode whose stationary response the frequency grid resolves: at
#: :data:`POINTS_PER_DECADE` its resonance's half-power width (2 zeta f) spans 3.5 points.
def least_resolved_damping(points_per_decade: int = POINTS_PER_DECADE) -> float:
    """The damping ratio below which :func:`spectral_figures` refuses a mode (see above)."""
    return 0.5 * 3.5 * math.log(10.0) / points_per_decade


def state_matrix(rm: ReferenceModel, k: np.ndarray | None = None) -> np.ndarray:
    """The state matrix of the linear motion ``M q'' + C q' + K q = 0`` of ``rm`` (``k``:
    another stiffness of the steel springs and tyres, e.g. the tangent one), states ``(q,
    q')`` and, per air spring with a reservoir, its pressure
    (:meth:`ReferenceModel.linear_state_matrix`): 8 x 8 without one."""
    return rm.linear_state_matrix(k)


def modes(rm: ReferenceModel) -> list[tuple[float, float, float]]:
    """``(natural frequency [Hz], damping ratio, real part [1/s])`` of each mode of the
    linear model ``rm`` (its state matrix's eigenvalues, one per conjugate pair or real
    root), from the slowest-decaying."""
    out = []
    for lam in np.linalg.eigvals(state_matrix(rm)):
        if lam.imag < 0:
            continue  # its conjugate stands for the pair
        w = abs(lam)
        out.append((w / (2 * math.pi), -lam.real / w if w > 0 else math.inf, lam.real))
    return sorted(out, key=lambda m: -m[2])


def check_damped(rm: ReferenceModel, points_per_decade: int = POINTS_PER_DECADE) -> None:
    """Refuse a model with a mode that is undamped or unstable (its stationary variance is
    infinite: no stationary figures exist) or too lightly damped for the frequency grid.

    Raises
    ------
    SpectralError
        Naming the mode's frequency and damping ratio.
    """
    least = least_resolved_damping(points_per_decade)
    for f_hz, zeta, real in modes(rm):
        if not real < 0.0:
            what = "undamped" if real == 0.0 or abs(real) < 1e-12 * max(2 * math.pi * f_hz, 1)\
                else "unstable"
            raise SpectralError(f"the mode at {f_hz:.4g} Hz is {what} (real part {real:.3g} "
                                f"1/s): its stationary variance is infinite, so there are no "
                                f"exact stationary figures; give it damping (c_sf, c_sr, c_tf, "
                                f"c_tr)")
        if zeta < least:
            raise SpectralError(f"the mode at {f_hz:.4g} Hz has a damping ratio of {zeta:.3g}, "
                                f"below the {least:.3g} whose resonance the frequency grid "
                                f"resolves: its variance is nearly infinite and not computed "
                                f"exactly; give it damping (c_sf, c_sr, c_tf, c_tr)")


def linearised_figures(params: dict, points_per_decade: int = POINTS_PER_DECADE,
                       model: ReferenceModel | None = None) -> SpectralResult:
    """:func:`spectral_figures` of any design on an ISO 8608 road, its springs linearised about
    the mode's equilibrium (tangent stiffness ``k + 3 k' d^2`` at the static deflections in
    preloaded mode, ``k`` at zero in paper mode): exact for a linear design, an approximation
    (good for small motions about the equilibrium) for a nonlinear one. The record planner
    takes its bandwidths from here (:mod:`halftruck.model.record_plan`). ``model``: the
    :func:`linearised_model` of ``params`` when the caller already has it (its static
    equilibrium is most of the cost)."""
    p = {**defaults(), **params}
    if p["road"] != ROAD_ISO:
        raise SpectralError(f"road = {p['road']}: spectral figures need an ISO 8608 road")
    return _figures(p, model if model is not None else linearised_model(p), points_per_decade)


def linearised_model(params: dict) -> ReferenceModel:
    """The reference's matrices of ``params`` with ``K`` its tangent stiffness at the mode's
    equilibrium (see :func:`linearised_figures`)."""
    p = {**defaults(), **params}
    rm = reference_model(p)
    rm.K = rm.tangent_stiffness(rm.q_eq)
    return rm


def reference_model(p: dict) -> ReferenceModel:
    """The :class:`ReferenceModel` of ``p``; SpectralError (one line) when it has no static
    equilibrium (a tyre or spring too soft to carry its load)."""
    try:
        return ReferenceModel(p)
    except RuntimeError as exc:  # the wheel loads' static equilibrium
        raise SpectralError(f"these parameters have no static equilibrium to vibrate about "
                            f"({' '.join(str(exc).split())}); check the spring and tyre "
                            f"stiffnesses") from None


def band_grid(p: dict, points_per_decade: int = POINTS_PER_DECADE
              ) -> tuple[np.ndarray, np.ndarray]:
    """The spatial frequencies [cycle/m] of the ISO band of ``p`` (geometric, an even number of
    Simpson intervals) and the road's displacement PSD ``Gd`` there [m^3]."""
    return _band(float(p["road_n_min"]), float(p["road_n_max"]), points_per_decade,
                 iso_gd_n0(p), p["road_waviness"])


@functools.lru_cache(maxsize=32)
def _band(n_min: float, n_max: float, points_per_decade, gd_n0: float, waviness
          ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`band_grid` of its scalars, kept (read-only arrays): a study's designs share it."""
    count = max(int(points_per_decade * math.log10(n_max / n_min)), 64)
    count += count % 2  # Simpson: an even number of intervals
    n = np.geomspace(n_min, n_max, count + 1)
    gd = gd_n0 * (n / ISO_N0) ** (-waviness)
    n.flags.writeable = gd.flags.writeable = False
    return n, gd


def gaussian_figures(sigma_load: tuple, sigma_tyre: tuple, wheel_loads: tuple,
                     rho: float) -> dict:
    """The wheel-load figures of Gaussian dynamic wheel loads of r.m.s. ``sigma_load`` and tyre
    spring forces of r.m.s. ``sigma_tyre`` (front, rear) [N] on static loads ``wheel_loads``:
    DLC, the fourth-power road-stress factor ``1 + 6 DLC^2 + 3 DLC^4`` (the mean of ``(1 -
    F_w / W)^4``), road damage ``3 (sigma_tf^4 + rho sigma_tr^4)`` and the time a linear tyre
    would pull, ``Q(1 / DLC)``."""
    out = {}
    for axle, sigma, w in zip("fr", sigma_load, wheel_loads):
        dlc = float(sigma) / float(w)
        out[f"dlc_{axle}"] = dlc
        out[f"road_stress_{axle}"] = 1.0 + 6.0 * dlc**2 + 3.0 * dlc**4
        out[f"pull_fraction_{axle}"] = float(ndtr(-1.0 / dlc)) if dlc > 0 else 0.0
    out["road_damage"] = 3.0 * (float(sigma_tyre[0]) ** 4 + rho * float(sigma_tyre[1]) ** 4)
    return out


def _figures(p: dict, rm: ReferenceModel, points_per_decade: int) -> SpectralResult:
    """The figures of the (linear, or linearised) model ``rm`` on the ISO road of ``p``."""
    n, gd = band_grid(p, points_per_decade)
    count = n.size - 1
    n_min, n_max, v = float(n[0]), float(n[-1]), float(p["V"])
    transfer = frequency_response(p, 2.0 * np.pi * n * v, rm)
    sigma, bandwidth = {}, {}  # of the signals, and the equivalent bandwidths [cycle/m]
    psds = np.abs(np.stack([transfer[name] for name in SIGNALS])) ** 2 * gd  # [unit^2/(c/m)]
    variances, squares = simpson(psds, x=n, axis=-1), simpson(psds**2, x=n, axis=-1)
    for name, var, square in zip(SIGNALS, map(float, variances), map(float, squares)):
        sigma[name] = math.sqrt(var)
        bandwidth[name] = var**2 / square if var > 0 else math.inf
    loads = gaussian_figures((sigma["F_wf"], sigma["F_wr"]), (sigma["F_tf"], sigma["F_tr"]),
                             rm.wheel_loads, p["rho"])
    figures = {
        "dlc_f": loads["dlc_f"], "dlc_r": loads["dlc_r"],
        "road_stress_f": loads["road_stress_f"], "road_stress_r": loads["road_stress_r"],
        "road_damage": loads["road_damage"],
        "ride_rms": sigma["a_s"], "ride_rms_w": sigma["a_w"],
        "travel_rms_f": sigma["defl_f"], "travel_rms_r": sigma["defl_r"],
        "pull_fraction_f": loads["pull_fraction_f"], "pull_fraction_r": loads["pull_fraction_r"],
    }
    notes = []
    if rm.air:
        notes.append("the air springs are linearised about their levelled state (the pipe's "
                     "flow at its laminar slope): exact for that linear spring, an "
                     "approximation of the polytropic one for small strokes")
    worst = max(figures["pull_fraction_f"], figures["pull_fraction_r"])
    if worst > 1e-4:
        notes.append(f"a linear tyre would pull on the road {100 * worst:.3g} % of the time: "
                     f"a real tyre lifts off then, and the simulated (preloaded) figures differ")
    return SpectralResult(params=p, figures=figures, sigma=sigma, bandwidth=bandwidth,
                          band=(n_min, n_max), points=count + 1, notes=notes)


def output_psd(params: dict, f_hz: np.ndarray, names=("F_wf", "a_s")) -> dict:
    """Exact one-sided temporal PSDs ``|H_x(2 pi f)|^2 Gd(f / V) / V`` of the outputs ``names``
    (:func:`frequency_response`'s) of a linear design on its ISO 8608 road at frequencies
    ``f_hz`` [Hz], zero outside the road's band: what a Welch estimate of a simulated record
    converges to [unit^2 / Hz]."""
    p = check_linear(params)
    f = np.asarray(f_hz, dtype=float)
    v = float(p["V"])
    n = f / v
    inside = (n >= p["road_n_min"]) & (n <= p["road_n_max"])
    gd = np.zeros_like(n)
    gd[inside] = iso_gd_n0(p) * (n[inside] / ISO_N0) ** (-p["road_waviness"])
    transfer = frequency_response(p, 2.0 * np.pi * f)
    return {name: np.abs(transfer[name]) ** 2 * gd / v for name in names}


def exact_figures(params: dict) -> dict | None:
    """The exact stationary :data:`FIGURES` of ``params`` when it is a linear design on an ISO
    8608 road (what a random-road estimate is checked against), else None (an air spring's
    figures here are its linearisation's: an approximation, not the design's exact value)."""
    try:
        p = check_linear(params)
    except SpectralError:
        return None
    if has_air(p):
        return None
    return dict(spectral_figures(params).figures)


def spectral_study(params: dict, roads: list, speeds_kmh: list) -> list[tuple]:
    """``(road, speed [km/h], SpectralFigures)`` of ``params`` on every ISO road at every
    speed, road-major."""
    return [(road, v, spectral_figures({**params, **road.params, "V": v / 3.6}))
            for road in roads for v in speeds_kmh]
