"""The linear twin: the design linearised about its static equilibrium, on the same road.

A random-road figure of the full (nonlinear) model is one noisy sample; the same figure of its
linearisation on the *same* road is a second sample, highly correlated with the first, whose
expectation is known exactly (the spectral method of the driver). The twin makes that second
sample inside the FMU, so every host gets it:

* **The linearisation.** The springs' tangent stiffness at the static deflection,
  ``k1 + 3 k2 d0f^2`` and ``k3 + 3 k4 d0r^2`` (``d0`` the signed static deflection of the
  preloaded mode, 0 in paper mode), the passive dampers ``c_sf``, ``c_sr`` (also under a
  semi-active law: any twin with a known expectation serves), and the linear tyres, which may
  pull on the road (no lift-off). States: the motion ``(y_s, theta, y_uf, y_ur)`` and its rates
  (deviations from the equilibrium, as the full model's) and the eight ISO 2631-1 Wk filter
  states of its CG acceleration, in the kernel's sections (:func:`.comfort.wk_sections`).
* **The propagation is exact.** ``z' = A z + B u`` over each twin step of :data:`TWIN_STEP`
  (a whole number of solver steps), the road under each wheel taken as the quintic through
  its elevation and rate at the step's start, midpoint and end (the road table's rows):
  ``z(t + H) = Phi z + G r`` with ``Phi = exp(A H)`` and ``G`` from Van Loan's augmented
  exponential (no RK4 error, stable at any step). One step costs about 400 multiply-adds once
  every 10 ms, against four evaluations of the nonlinear model every 1-ms solver step.
* **Its figures** are sample means at the twin's step ends inside the analysed window (each
  sample of a stationary process has the process's variance, so the means are unbiased for the
  stationary figures, as the full model's integrals are): the DLC and road-stress factor of the
  wheel loads, road damage of the tyre spring forces, r.m.s. of ``a_s``, ``a_w`` and the travels
  (:data:`TWIN_NAMES`, each the twin of the full model's index of the same name without
  ``twin_``).
* **A stationary start.** With ``twin_lead_in`` the twin alone drives the first stretch of the
  road (from the start's state); the full model then takes the twin's state over. For a linear
  design without lift-off that state is already stationary; for a nonlinear one only the
  mismatch between the two models is left to decay in the full model's own lead-in.

Pure Python on lists (numpy only to speed up the matrix exponential when present); the
propagation loop is a kernel of :mod:`._jit`.
"""

from __future__ import annotations

import math
from collections import OrderedDict

from . import _jit
from . import kernel as K
from ._jit import kernel
from .comfort import N_SECTIONS, wk_sections
from .twin_names import TWIN_NAMES, TWIN_OF  # noqa: F401  (re-exported: the twin's names)


#: Twin step [s] (rounded down to a whole number of solver steps, at least one): with the
#: road's quintic over it, a linear design's twin agrees with the full model to about 3e-5 in
#: every figure over 200 s of ISO class C at 80 km/h (5e-7 at a 1-ms step, 1e-3 at 20 ms:
#: measured; tests/test_twin.py holds it to 2e-4).
TWIN_STEP = 0.01

#: Twin steps per step of the virtual lead-in (before the hand-over): 40 ms, where the road's
#: quintic still follows every wave the body modes answer (2 Hz and below: waves of 10 m and
#: more at truck speeds) and the wheels' misfollowed fast motion decays in a tenth of a
#: second of the full model's own lead-in.
VIRTUAL_STEPS = 4

N_MOTION = 8
#: The air springs' moved air (front, rear) after the Wk states: zero rows for a steel spring.
Z_GAS = N_MOTION + 2 * N_SECTIONS  # 16
N_TWIN = Z_GAS + 2  # 18
N_INPUT = 4
#: Running sums of the twin (flat vector): sample count, then per sample sums of f_f, f_f^2,
#: (1 - f_f)^4, f_r, f_r^2, (1 - f_r)^4 (f = F_w / W), F_tf^4, F_tr^4, a_s^2, a_w^2, d_f^2, d_r^2.
(Q_COUNT, Q_FF, Q_FF2, Q_PF4, Q_FR, Q_FR2, Q_PR4, Q_TF4, Q_TR4, Q_AS2, Q_AW2, Q_DF2,
 Q_DR2) = range(13)
N_QUAD = 13
# The output coefficients of the packed vector (see :func:`pack`).
(O_KTF, O_KTR, O_CTF, O_CTR, O_INV_WF, O_INV_WR, O_A1, O_A2, O_KF, O_KR, O_CF, O_CR,
 O_INV_MS, O_GF, O_GR) = range(15)
O_AW = 15  # a_w's row over the 18 states (a_w = row . z + d a_s), then d
N_OUT = O_AW + N_TWIN + 1


def tangent_stiffness(p: dict, d0f: float, d0r: float, air: tuple = (None, None)
                      ) -> tuple[float, float]:
    """The springs' tangent stiffness [N/m] at the signed static deflections ``d0f, d0r`` [m]
    (``F = k d + k' d^3``: ``dF/dd = k + 3 k' d^2``); an air spring's (``air``: front and rear
    :class:`~.air_spring.AirSpring` or None) with its moved air held, ``k_high``."""
    steel = (float(p["k1"]) + 3.0 * float(p["k2"]) * d0f * d0f,
             float(p["k3"]) + 3.0 * float(p["k4"]) * d0r * d0r)
    return tuple(k if spring is None else spring.stiffness_high()
                 for k, spring in zip(steel, air))


def gas_coupling(air: tuple) -> tuple[float, float]:
    """``dF/dxi`` [N] of each axle's linearised spring force (the kernel's pull convention):
    ``n p_0 A_0`` of an air spring with a reservoir, 0 otherwise."""
    return tuple(0.0 if spring is None or spring.reservoir == 0.0
                 else spring.n * spring.p0 * spring.area for spring in air)


def linear_system(p: dict, d0f: float, d0r: float, air: tuple = (None, None)
                  ) -> tuple[list, list, list]:
    """``(A, B, aw_row)`` of the twin of ``p`` about the signed static deflections [m]: ``A``
    18 x 18 and ``B`` 18 x 4 as lists of rows, ``aw_row`` the 19 coefficients of ``a_w`` over
    the 18 states and ``a_s``.

    Each row is a linear form over ``(z, u)`` (22 entries), built as the kernel's equations
    read (:mod:`.kernel`), with the springs at their tangent stiffness, linear tyres and each
    air spring's pipe at its slope at zero flow (laminar): ``xi' = (n p_0 / a) (A_0 x / V_0 -
    xi (1 + V_0 / V_r))``, ``x = -d`` the compression, ``a = R_lam m_b0``.
    """
    n = N_TWIN + N_INPUT

    def form(**terms):
        row = [0.0] * n
        for index, value in terms.items():
            row[int(index[1:])] += value
        return row

    def comb(*pairs):
        row = [0.0] * n
        for c, r in pairs:
            for j in range(n):
                row[j] += c * r[j]
        return row

    a1, a2 = float(p["a1"]), float(p["a2"])
    kf, kr = tangent_stiffness(p, d0f, d0r, air)
    gf, gr = gas_coupling(air)
    # z: 0 y_s, 1 theta, 2 y_uf, 3 y_ur, 4-7 rates, 8-15 Wk, 16-17 xi; u at 18 + (y_rf, v_rf,
    # y_rr, v_rr)
    u0 = N_TWIN
    d_f = form(x0=1.0, x1=a1, x2=-1.0)
    d_r = form(x0=1.0, x1=-a2, x3=-1.0)
    dd_f = form(x4=1.0, x5=a1, x6=-1.0)
    dd_r = form(x4=1.0, x5=-a2, x7=-1.0)
    f_f = comb((float(p["c_sf"]), dd_f), (kf, d_f), (gf, form(**{f"x{Z_GAS}": 1.0})))
    f_r = comb((float(p["c_sr"]), dd_r), (kr, d_r), (gr, form(**{f"x{Z_GAS + 1}": 1.0})))
    w_f = comb((float(p["k_tf"]), form(**{"x2": 1.0, f"x{u0}": -1.0})),
               (float(p["c_tf"]), form(**{"x6": 1.0, f"x{u0 + 1}": -1.0})))
    w_r = comb((float(p["k_tr"]), form(**{"x3": 1.0, f"x{u0 + 2}": -1.0})),
               (float(p["c_tr"]), form(**{"x7": 1.0, f"x{u0 + 3}": -1.0})))
    a_s = comb((-1.0 / float(p["m_s"]), f_f), (-1.0 / float(p["m_s"]), f_r))
    rows = [form(x4=1.0), form(x5=1.0), form(x6=1.0), form(x7=1.0), a_s,
            comb((-a1 / float(p["I_s"]), f_f), (a2 / float(p["I_s"]), f_r)),
            comb((1.0 / float(p["m_uf"]), f_f), (-1.0 / float(p["m_uf"]), w_f)),
            comb((1.0 / float(p["m_ur"]), f_r), (-1.0 / float(p["m_ur"]), w_r))]
    # The Wk sections in series, as comfort_derivatives integrates them: each section's output
    # is the next one's input; a_s has no direct road feed-through (its forces are the states').
    u = a_s
    aw_row = [0.0] * (N_TWIN + 1)
    aw_row[N_TWIN] = 1.0  # a_w = (aw_row[:16] . z) + aw_row[16] a_s, built below
    carried = [0.0] * N_TWIN  # the part of u over the Wk states
    gain = 1.0  # the part of u that is a_s itself
    for j, (c0, c1, cc1, cc2, dd) in enumerate(wk_sections()):
        o = N_MOTION + 2 * j
        rows.append(form(**{f"x{o + 1}": 1.0}))
        rows.append(comb((1.0, u), (1.0, form(**{f"x{o}": -c0, f"x{o + 1}": -c1}))))
        u = comb((dd, u), (1.0, form(**{f"x{o}": cc1, f"x{o + 1}": cc2})))
        carried = [dd * v for v in carried]
        carried[o] += cc1
        carried[o + 1] += cc2
        gain *= dd
    for j, (spring, d) in enumerate(zip(air, (d_f, d_r))):
        if spring is None or spring.reservoir == 0.0:
            rows.append(form())
            continue
        a = spring.coefficients()
        rate = spring.n * spring.p0 / a[7]  # n p_0 / (R_lam m_b0)
        rows.append(comb((-rate * spring.area / spring.volume, d),
                         (-rate * (1.0 + spring.volume / spring.reservoir),
                          form(**{f"x{Z_GAS + j}": 1.0}))))
    aw_row[:N_TWIN] = carried
    aw_row[N_TWIN] = gain
    a_rows = [r[:N_TWIN] for r in rows]
    b_rows = [r[N_TWIN:] for r in rows]
    return a_rows, b_rows, aw_row


# -- the exact discretisation ----------------------------------------------------------------

def _matmul(a, b):
    n, m, q = len(a), len(b), len(b[0])
    out = []
    for i in range(n):
        ai = a[i]
        row = [0.0] * q
        for k in range(m):
            c = ai[k]
            if c != 0.0:
                bk = b[k]
                for j in range(q):
                    row[j] += c * bk[j]
        out.append(row)
    return out


def expm_array(m):
    """:func:`expm` of a numpy array, as a numpy array (numpy present)."""
    return expm(m, keep_array=True)


def expm(m: list, keep_array: bool = False) -> list:
    """``exp(m)`` of a square matrix (list of rows) by scaling and squaring of its Taylor
    series (order 18 at norm <= 1/2: truncation below 1e-22), numpy's products when present."""
    n = len(m)
    np = _jit._np
    if np is not None:
        a = np.asarray(m, dtype=float)
        norm = float(np.abs(a).sum(axis=1).max())
    else:
        norm = max(sum(abs(v) for v in row) for row in m)
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    scale = 2.0 ** -squarings
    if np is not None:
        a = a * scale
        result = np.eye(n)
        term = np.eye(n)
        for k in range(1, 19):
            term = term @ a / k
            result = result + term
        for _ in range(squarings):
            result = result @ result
        return result if keep_array else result.tolist()
    a = [[v * scale for v in row] for row in m]
    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, 19):
        term = [[v / k for v in row] for row in _matmul(term, a)]
        result = [[x + y for x, y in zip(r, t)] for r, t in zip(result, term)]
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


def _solve(m: list, rhs: list) -> list:
    """``m^-1 rhs`` by Gaussian elimination with partial pivoting (small dense systems)."""
    n = len(m)
    a = [list(row) + list(r) for row, r in zip(m, rhs)]
    for col in range(n):
        piv = max(range(col, n), key=lambda i: abs(a[i][col]))
        a[col], a[piv] = a[piv], a[col]
        for i in range(n):
            if i != col and a[i][col] != 0.0:
                f = a[i][col] / a[col][col]
                a[i] = [x - f * y for x, y in zip(a[i], a[col])]
    return [[x / a[i][i] for x in a[i][n:]] for i in range(n)]


#: The road's values a twin step reads per wheel, in the road table's order: the elevation and
#: its rate at the step's start, midpoint and end (rows 2i, 2i+1, 2i+2).
_HERMITE_POINTS = ((0.0, 0), (0.0, 1), (0.5, 0), (0.5, 1), (1.0, 0), (1.0, 1))


def _hermite_to_taylor() -> list:
    """6 x 6 ``T``: the Taylor coefficients ``y^(k)(0) H^k`` (k = 0..5) of the quintic through
    the values and rates of :data:`_HERMITE_POINTS` (time scaled by the step H, rates times H)
    are ``T`` times those six numbers."""
    # Row (sigma, d): d-th derivative of sum_k c_k sigma^k / k! at sigma.
    rows = []
    for sigma, d in _HERMITE_POINTS:
        rows.append([sigma ** (k - d) / math.factorial(k - d) if k >= d else 0.0
                     for k in range(6)])
    return _solve(rows, [[1.0 if i == j else 0.0 for j in range(6)] for i in range(6)])


#: :func:`_hermite_to_taylor`, a constant: computed once.
_TAYLOR = _hermite_to_taylor()


def discretise(a_rows: list, b_rows: list, h: float) -> tuple[list, list]:
    """``(Phi, G)`` of ``z' = A z + B u`` over a step ``h`` [s], exactly, for a road whose
    elevation under each wheel is the quintic through its values and rates at the step's
    start, midpoint and end: ``z(h) = Phi z(0) + G r``, ``r`` the 12 road-table entries of those
    three rows ``(y_rf, y_rf', y_rr, y_rr')``, ``Phi`` n x n and ``G`` n x 12.

    The road's velocity columns of ``B`` (the tyre dampers) act on the same quintic's
    derivative, so the input is one consistent road. Van Loan: the augmented state ``(z, w_0 ..
    w_5)`` per wheel with ``w_k = y^(k)``, ``z' = A z + B_y w_0 + B_v w_1``, ``w_k' = w_(k+1)``,
    ``w_5' = 0``: the top row of its exponential maps the Taylor coefficients at the start, which
    :func:`_hermite_to_taylor` makes of the table's entries.
    """
    return discretise_steps(a_rows, b_rows, h, 1)[0]


def discretise_steps(a_rows: list, b_rows: list, h: float, ratio: int) -> list:
    """:func:`discretise` over ``h`` and, for ``ratio`` > 1, also over ``ratio h``: a list of
    one or two ``(Phi, G)``.

    The longer step's augmented exponential is the shorter one's to the power ``ratio``
    (``exp(M ratio h) = exp(M h)^ratio``; in the scaled time of each step the chain's ``w_k``
    carry ``h^k``, so the power is rescaled by ``ratio^k``): two matrix products for
    ``ratio`` 4 instead of a second exponential, the same matrices to round-off.
    """
    n = len(a_rows)
    e = _augmented(a_rows, b_rows, h)
    out = [_step_matrices(e, n, h)]
    if ratio > 1:
        out.append(_step_matrices(_rescaled(_power(e, ratio), n, ratio), n, ratio * h))
    return out


_CHAIN = 6  # the Taylor coefficients of one wheel's road quintic (w_0 .. w_5)


def _augmented(a_rows: list, b_rows: list, h: float):
    """Van Loan's augmented exponential of a step ``h`` in scaled time (see :func:`discretise`):
    a numpy array with numpy, else a list of rows."""
    n = len(a_rows)
    chain = _CHAIN
    size = n + 2 * chain
    np = _jit._np
    if np is not None:
        a, b = np.array(a_rows, dtype=float), np.array(b_rows, dtype=float)
        big = np.zeros((size, size))
        big[:n, :n] = a * h
        for wheel in range(2):
            o = n + chain * wheel
            big[:n, o] = b[:, 2 * wheel] * h
            big[:n, o + 1] = b[:, 2 * wheel + 1]
            for k in range(chain - 1):
                big[o + k, o + k + 1] = 1.0
        return expm_array(big)
    big = [[0.0] * size for _ in range(size)]
    for i in range(n):
        for j in range(n):
            big[i][j] = a_rows[i][j] * h
        for wheel in range(2):
            o = n + chain * wheel
            big[i][o] = b_rows[i][2 * wheel] * h          # elevation: w_0
            big[i][o + 1] = b_rows[i][2 * wheel + 1]      # rate: w_1 / h in scaled time
    for wheel in range(2):
        o = n + chain * wheel
        for k in range(chain - 1):
            big[o + k][o + k + 1] = 1.0  # scaled time: w_k' = w_(k+1) with w_k = y^(k) h^k
    return expm(big)


def _power(e, ratio: int):
    """``e^ratio`` (``ratio`` >= 1) by repeated squaring."""
    np = _jit._np
    mul = (lambda x, y: x @ y) if np is not None else _matmul
    result = None
    while True:
        if ratio & 1:
            result = e if result is None else mul(result, e)
        ratio >>= 1
        if not ratio:
            return result
        e = mul(e, e)


def _rescaled(e, n: int, ratio: int):
    """The augmented exponential ``e`` of a step in the scaled time of a step ``ratio`` times
    as long: ``D e D^-1`` with ``D`` 1 on the states and ``ratio^k`` on each chain's ``w_k``."""
    scale = [1.0] * n + [float(ratio) ** k for _ in range(2) for k in range(_CHAIN)]
    np = _jit._np
    if np is not None:
        d = np.array(scale)
        return e * d[:, None] / d[None, :]
    return [[v * scale[i] / scale[j] for j, v in enumerate(row)] for i, row in enumerate(e)]


def _step_matrices(e, n: int, h: float) -> tuple[list, list]:
    """``(Phi, G)`` of a step ``h`` from its augmented exponential ``e`` (lists of rows)."""
    chain = _CHAIN
    np = _jit._np
    if np is not None:
        taylor = np.array(_TAYLOR)  # (k, q)
        g = np.zeros((n, 12))
        for wheel in range(2):
            o = n + chain * wheel
            mapped = e[:n, o:o + chain] @ taylor  # (n, q)
            for q, (sigma, d) in enumerate(_HERMITE_POINTS):
                col = 4 * int(round(2 * sigma)) + 2 * wheel + d
                g[:, col] = mapped[:, q] * (h if d == 1 else 1.0)
        return e[:n, :n].tolist(), g.tolist()
    phi = [row[:n] for row in e[:n]]
    taylor = _TAYLOR
    g = []
    for i in range(n):
        row = [0.0] * 12
        for wheel in range(2):
            o = n + chain * wheel
            gamma = e[i][o:o + chain]
            for q, (sigma, d) in enumerate(_HERMITE_POINTS):
                # The table entry: row 2 sigma of the step, column 2 wheel + d; a rate enters
                # scaled by h.
                col = 4 * int(round(2 * sigma)) + 2 * wheel + d
                scale = h if d == 1 else 1.0
                row[col] = sum(gamma[k] * taylor[k][q] for k in range(chain)) * scale
        g.append(row)
    return phi, g


#: Discretisations kept per process (key: the twin's coefficients and the step): an
#: optimisation runs each design on several realisations in a row.
_CACHE_SIZE = 64
_cache: OrderedDict = OrderedDict()


def pack(p: dict, d0f: float, d0r: float, wheel_loads: tuple, h: float,
         air: tuple = (None, None)):
    """The flat vectors the propagation kernel reads: ``(phi, g, cols, n_cols, out, gas)`` for
    the twin of ``p`` with twin step ``h`` [s]; ``cols`` lists the input columns of ``g`` that
    are not all zero (a tyre without damping takes no road velocity), ``out`` the output
    coefficients, ``gas`` 1 when an air spring has a reservoir (its states move), else 0."""
    return pack_steps(p, d0f, d0r, wheel_loads, h, air, 1)[0]


def pack_steps(p: dict, d0f: float, d0r: float, wheel_loads: tuple, h: float,
               air: tuple = (None, None), ratio: int = 1) -> list:
    """:func:`pack`'s vectors for the twin step ``h`` [s] and, for ``ratio`` > 1, also for
    the step ``ratio h`` (the virtual lead-in's): a list of one or two. The two come from one
    linear system and one exponential (:func:`discretise_steps`)."""
    kf, kr = tangent_stiffness(p, d0f, d0r, air)
    gf, gr = gas_coupling(air)
    names = ("m_s", "I_s", "m_uf", "m_ur", "a1", "a2", "k_tf", "k_tr", "c_tf", "c_tr",
             "c_sf", "c_sr")
    key = (tuple(float(p[name]) for name in names), kf, kr, float(h), int(ratio),
           tuple(tuple(spring.coefficients()) + (spring.reservoir,) if spring else ()
                 for spring in air))
    hit = _cache.get(key)
    if hit is None:
        a_rows, b_rows, aw_row = linear_system(p, d0f, d0r, air)
        hit = []
        for phi, g in discretise_steps(a_rows, b_rows, h, ratio):
            cols = [j for j in range(3 * N_INPUT) if any(row[j] != 0.0 for row in g)]
            # By columns (see propagate).
            flat_phi = [phi[a][b] for b in range(N_TWIN) for a in range(N_TWIN)]
            flat_g = [g[a][j] for j in cols for a in range(N_TWIN)]
            hit.append((flat_phi, flat_g, cols))
        hit = (hit, aw_row)
        _cache[key] = hit
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    steps, aw_row = hit
    out = [float(p["k_tf"]), float(p["k_tr"]), float(p["c_tf"]), float(p["c_tr"]),
           1.0 / wheel_loads[0], 1.0 / wheel_loads[1], float(p["a1"]), float(p["a2"]),
           kf, kr, float(p["c_sf"]), float(p["c_sr"]), 1.0 / float(p["m_s"]), gf, gr
           ] + list(aw_row)
    return [(_jit.array(flat_phi), _jit.array(flat_g or [0.0]), _jit.array(cols or [0.0]),
             len(cols), _jit.array(out), 1 if (gf or gr) else 0)
            for flat_phi, flat_g, cols in steps]


@kernel
def propagate(z, phi, g, cols, n_cols, road, n_steps, counting_from, quad, out, gas):
    """``n_steps`` exact twin steps of ``z`` (18 states) in place.

    ``phi`` (18 x 18) and ``g`` (18 x ``n_cols``) are stored by columns; ``road`` is the flat
    table at the steps' :func:`~.kernel.stage_times` (four entries a row: row ``2i`` the start
    of step ``i``, ``2i+1`` its midpoint, ``2i+2`` its end); ``cols`` the ``n_cols`` input
    columns ``g`` keeps (of ``(u0, um, u1)``, 12 in all). From step index ``counting_from`` on,
    each step's end state adds its sample to ``quad``. ``gas`` 0: no air spring has a
    reservoir, and the moved-air states (zero rows and columns) are skipped.

    Written out over the 18 entries: independent sums in scalars run about twice as fast as a
    loop over a scratch array (measured), in the same order (the same numbers). The Wk states
    feed only the Wk rows, and are skipped elsewhere.
    """
    for i in range(n_steps):
        r = 8 * i
        t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11, t12, t13, t14, t15, t16, t17 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        for b in range(8):
            zb = z[b]
            o = 18 * b
            t0 += phi[o + 0] * zb
            t1 += phi[o + 1] * zb
            t2 += phi[o + 2] * zb
            t3 += phi[o + 3] * zb
            t4 += phi[o + 4] * zb
            t5 += phi[o + 5] * zb
            t6 += phi[o + 6] * zb
            t7 += phi[o + 7] * zb
            t8 += phi[o + 8] * zb
            t9 += phi[o + 9] * zb
            t10 += phi[o + 10] * zb
            t11 += phi[o + 11] * zb
            t12 += phi[o + 12] * zb
            t13 += phi[o + 13] * zb
            t14 += phi[o + 14] * zb
            t15 += phi[o + 15] * zb
        for b in range(8, 16):
            zb = z[b]
            o = 18 * b
            t8 += phi[o + 8] * zb
            t9 += phi[o + 9] * zb
            t10 += phi[o + 10] * zb
            t11 += phi[o + 11] * zb
            t12 += phi[o + 12] * zb
            t13 += phi[o + 13] * zb
            t14 += phi[o + 14] * zb
            t15 += phi[o + 15] * zb
        if gas:
            # The moved air: its rows over the motion and the road, and its columns (which
            # feed every row). Apart from the steel truck's loops, which stay at 16 sums.
            for b in range(8):
                zb = z[b]
                o = 18 * b
                t16 += phi[o + 16] * zb
                t17 += phi[o + 17] * zb
            for b in range(16, 18):
                zb = z[b]
                o = 18 * b
                t0 += phi[o + 0] * zb
                t1 += phi[o + 1] * zb
                t2 += phi[o + 2] * zb
                t3 += phi[o + 3] * zb
                t4 += phi[o + 4] * zb
                t5 += phi[o + 5] * zb
                t6 += phi[o + 6] * zb
                t7 += phi[o + 7] * zb
                t8 += phi[o + 8] * zb
                t9 += phi[o + 9] * zb
                t10 += phi[o + 10] * zb
                t11 += phi[o + 11] * zb
                t12 += phi[o + 12] * zb
                t13 += phi[o + 13] * zb
                t14 += phi[o + 14] * zb
                t15 += phi[o + 15] * zb
                t16 += phi[o + 16] * zb
                t17 += phi[o + 17] * zb
            for c in range(n_cols):
                uc = road[r + int(cols[c])]
                o = 18 * c
                t16 += g[o + 16] * uc
                t17 += g[o + 17] * uc
        for c in range(n_cols):
            uc = road[r + int(cols[c])]
            o = 18 * c
            t0 += g[o + 0] * uc
            t1 += g[o + 1] * uc
            t2 += g[o + 2] * uc
            t3 += g[o + 3] * uc
            t4 += g[o + 4] * uc
            t5 += g[o + 5] * uc
            t6 += g[o + 6] * uc
            t7 += g[o + 7] * uc
            t8 += g[o + 8] * uc
            t9 += g[o + 9] * uc
            t10 += g[o + 10] * uc
            t11 += g[o + 11] * uc
            t12 += g[o + 12] * uc
            t13 += g[o + 13] * uc
            t14 += g[o + 14] * uc
            t15 += g[o + 15] * uc
        z[0] = t0
        z[1] = t1
        z[2] = t2
        z[3] = t3
        z[4] = t4
        z[5] = t5
        z[6] = t6
        z[7] = t7
        z[8] = t8
        z[9] = t9
        z[10] = t10
        z[11] = t11
        z[12] = t12
        z[13] = t13
        z[14] = t14
        z[15] = t15
        z[16] = t16
        z[17] = t17
        if i >= counting_from:
            _sample(z, road, r + 8, quad, out)


@kernel
def fill_twin_times(start, h, first, n, out):
    """The :func:`~.kernel.stage_times` of the twin steps ``first .. first + n - 1`` on the
    grid ``start + j h`` [s] into ``out`` (``2 n + 1`` entries)."""
    for i in range(2 * n + 1):
        out[i] = start + (first + 0.5 * i) * h


@kernel(inline=True)
def _sample(z, road, r, quad, out):
    """Add the twin's sample at state ``z`` with the road row at ``road[r:r+4]`` to ``quad``."""
    a1 = out[6]
    a2 = out[7]
    d_f = z[0] + a1 * z[1] - z[2]
    d_r = z[0] - a2 * z[1] - z[3]
    f_f = out[10] * (z[4] + a1 * z[5] - z[6]) + out[8] * d_f + out[13] * z[16]
    f_r = out[11] * (z[4] - a2 * z[5] - z[7]) + out[9] * d_r + out[14] * z[17]
    t_f = out[0] * (z[2] - road[r])
    t_r = out[1] * (z[3] - road[r + 2])
    w_f = (t_f + out[2] * (z[6] - road[r + 1])) * out[4]
    w_r = (t_r + out[3] * (z[7] - road[r + 3])) * out[5]
    a_s = -(f_f + f_r) * out[12]
    a_w = out[15 + 18] * a_s
    for j in range(8, 16):
        a_w += out[15 + j] * z[j]
    quad[0] += 1.0
    quad[1] += w_f
    quad[2] += w_f * w_f
    q = (1.0 - w_f) * (1.0 - w_f)
    quad[3] += q * q
    quad[4] += w_r
    quad[5] += w_r * w_r
    q = (1.0 - w_r) * (1.0 - w_r)
    quad[6] += q * q
    q = t_f * t_f
    quad[7] += q * q
    q = t_r * t_r
    quad[8] += q * q
    quad[9] += a_s * a_s
    quad[10] += a_w * a_w
    quad[11] += d_f * d_f
    quad[12] += d_r * d_r


def figures(quad, rho: float) -> dict:
    """The :data:`TWIN_NAMES` from the twin's running sums (zeros and unit stress factors
    before its first sample)."""
    n = quad[Q_COUNT]
    if n <= 0:
        return {**dict.fromkeys(TWIN_NAMES, 0.0), "twin_road_stress_f": 1.0,
                "twin_road_stress_r": 1.0}

    def dlc(o):
        mean = quad[o] / n
        return math.sqrt(max(quad[o + 1] / n - mean * mean, 0.0))

    return {
        "twin_road_damage": (quad[Q_TF4] + rho * quad[Q_TR4]) / n,
        "twin_ride_rms": math.sqrt(max(quad[Q_AS2], 0.0) / n),
        "twin_ride_rms_w": math.sqrt(max(quad[Q_AW2], 0.0) / n),
        "twin_dlc_f": dlc(Q_FF), "twin_dlc_r": dlc(Q_FR),
        "twin_road_stress_f": quad[Q_PF4] / n, "twin_road_stress_r": quad[Q_PR4] / n,
        "twin_travel_rms_f": math.sqrt(max(quad[Q_DF2], 0.0) / n),
        "twin_travel_rms_r": math.sqrt(max(quad[Q_DR2], 0.0) / n),
    }


def twin_steps_per(solver_step: float) -> int:
    """Solver steps per twin step: :data:`TWIN_STEP` rounded down, at least one."""
    return max(1, int(math.floor(TWIN_STEP / solver_step + 1e-9)))


def full_state_from(z, state) -> None:
    """Put the twin's state ``z`` into the full model's ``state``: the motion (deviations from
    the equilibrium in both) and the Wk filter; the quadratures and the running mean square
    behind MTVV are left as they are; the air springs' moved air goes over too."""
    for j in range(N_MOTION):
        state[j] = z[j]
    for j in range(2 * N_SECTIONS):
        state[K.S_WK + j] = z[N_MOTION + j]
    state[K.S_GAS_F] = z[Z_GAS]
    state[K.S_GAS_R] = z[Z_GAS + 1]
