"""Physics of the shipped model (halftruck_phys) against closed forms and conservation laws."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from model_runs import outputs_of, run_model
from halftruck_phys import HalfTruckModel, ModelError
from halftruck_phys.parameters import G, TABLE3_LINEAR, TABLE4_NONLINEAR, defaults, validate
from halftruck_phys.statics import axle_loads, cubic_spring_deflection


def cardano(k, kc, w):
    """Real root of kc d^3 + k d - w = 0 by Cardano's formula (k, kc > 0: one real root)."""
    p, q = k / kc, -w / kc
    disc = math.sqrt(q * q / 4 + p**3 / 27)
    return np.cbrt(-q / 2 + disc) + np.cbrt(-q / 2 - disc)


@pytest.mark.parametrize("k,kc,w", [(66824.4, 3098210.0, 48750.0), (1e5, 1e8, 5e4),
                                    (5e5, 1e3, 4e4), (1e3, 1e8, 4e4), (2e5, 2e7, 1.0)])
def test_cubic_static_deflection_matches_cardano(k, kc, w):
    d = cubic_spring_deflection(k, kc, w)
    # Cardano loses digits to cancellation when k is small; the residual is the sharp check.
    assert d == pytest.approx(cardano(k, kc, w), rel=1e-9)
    assert k * d + kc * d**3 == pytest.approx(w, rel=1e-12)


def test_static_deflection_limits():
    assert cubic_spring_deflection(1e5, 0.0, 5e4) == pytest.approx(0.5, rel=1e-15)
    assert cubic_spring_deflection(0.0, 8e6, 1e6) == pytest.approx(0.5, rel=1e-14)
    assert cubic_spring_deflection(0.0, 0.0, 1.0) == math.inf
    assert cubic_spring_deflection(1e5, 1e6, 0.0) == 0.0


def test_axle_loads_balance_weight_and_moment():
    w_f, w_r = axle_loads(9000.0, 2.34, 2.885)
    assert w_f + w_r == pytest.approx(9000.0 * G, rel=1e-15)
    assert w_f * 2.34 == pytest.approx(w_r * 2.885, rel=1e-14)


def test_preloaded_model_rests_at_static_equilibrium_on_flat_road():
    m = run_model({**TABLE4_NONLINEAR, "gravity": True, "y_r": 0.0}, 3.0)
    out = m.outputs()
    assert max(abs(out[k]) for k in ("y_s", "theta", "y_uf", "y_ur")) < 1e-13
    c_f, c_r = m.static_deflection
    w_f, w_r = axle_loads(9000.0, 2.34, 2.885)
    assert 66824.4 * c_f + 3098210.0 * c_f**3 == pytest.approx(w_f, rel=1e-12)
    assert 66824.4 * c_r + 2098120.0 * c_r**3 == pytest.approx(w_r, rel=1e-12)


def mechanical_energy(m: HalfTruckModel) -> float:
    p = m.params
    s = m.state
    d_f = s[0] + p["a1"] * s[1] - s[2]
    d_r = s[0] - p["a2"] * s[1] - s[3]
    kinetic = 0.5 * (p["m_s"] * s[4] ** 2 + p["I_s"] * s[5] ** 2 + p["m_uf"] * s[6] ** 2
                     + p["m_ur"] * s[7] ** 2)
    springs = (0.5 * p["k1"] * d_f**2 + 0.25 * p["k2"] * d_f**4
               + 0.5 * p["k3"] * d_r**2 + 0.25 * p["k4"] * d_r**4)
    tyres = 0.5 * (p["k_tf"] * s[2] ** 2 + p["k_tr"] * s[3] ** 2)
    return kinetic + springs + tyres


def test_energy_is_conserved_without_damping_on_a_flat_road():
    m = HalfTruckModel()
    m.update({**TABLE4_NONLINEAR, "c_sf": 0.0, "c_sr": 0.0, "c_tf": 0.0, "c_tr": 0.0,
              "y_r": 0.0})
    m.initialize(0.0, 5.0)
    m.state[:4] = [0.05, 0.01, -0.02, 0.03]  # large enough that the cubic terms matter
    e0 = mechanical_energy(m)
    energies = []
    for t in np.arange(1, 51) * 0.1:
        m.advance(float(t))
        energies.append(mechanical_energy(m))
    drift = max(abs(e - e0) for e in energies) / e0
    assert drift < 1e-8
    # and it did move: the energy is exchanged, not frozen
    assert abs(m.state[0] - 0.05) > 1e-3


def linear_matrices(p):
    a1, a2 = p["a1"], p["a2"]
    M = np.diag([p["m_s"], p["I_s"], p["m_uf"], p["m_ur"]])
    Gm = np.array([[1, a1, -1, 0], [1, -a2, 0, -1]], dtype=float)
    K = Gm.T @ np.diag([p["k1"], p["k3"]]) @ Gm + np.diag([0, 0, p["k_tf"], p["k_tr"]])
    C = Gm.T @ np.diag([p["c_sf"], p["c_sr"]]) @ Gm + np.diag([0, 0, p["c_tf"], p["c_tr"]])
    return M, C, K


def test_linear_steady_state_matches_exact_frequency_response():
    # Strong dampers so that the transient has decayed to far below 1e-6 within 25 s.
    params = {**defaults(), **TABLE3_LINEAR, "c_sf": 2.0e4, "c_sr": 2.0e4,
              "c_tf": 700.0, "c_tr": 700.0}
    M, C, K = linear_matrices(params)
    w, yr = params["omega"], params["y_r"]
    td = (params["a1"] + params["a2"]) / params["V"]
    Bk = np.array([[0, 0], [0, 0], [params["k_tf"], 0], [0, params["k_tr"]]])
    Bc = np.array([[0, 0], [0, 0], [params["c_tf"], 0], [0, params["c_tr"]]])
    u_hat = yr * np.array([1.0, np.exp(-1j * w * td)])
    q_hat = np.linalg.solve(-w**2 * M + 1j * w * C + K, (Bk + 1j * w * Bc) @ u_hat)
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, 27.0)
    errs = []
    for t in np.arange(25.0, 27.0 + 1e-9, 0.01):
        m.advance(float(t))
        exact = np.imag(q_hat * np.exp(1j * w * t))
        errs.append(np.abs(m.state[:4] - exact) / np.abs(q_hat))
    assert np.max(errs) < 1e-6


def test_free_vibration_follows_each_undamped_mode_at_its_eigenfrequency():
    params = {**defaults(), **TABLE3_LINEAR}
    params.update({"c_sf": 0.0, "c_sr": 0.0, "c_tf": 0.0, "c_tr": 0.0, "y_r": 0.0})
    M, _, K = linear_matrices(params)
    lam, modes = np.linalg.eig(np.linalg.solve(M, K))
    freqs = np.sqrt(lam.real)
    # two body modes (bounce/pitch, ~1 Hz) and two wheel-hop modes (~3 Hz)
    assert sorted(freqs / (2 * np.pi))[1] < 1.5 < sorted(freqs / (2 * np.pi))[2]
    for j in range(4):
        phi = modes[:, j].real / np.max(np.abs(modes[:, j].real)) * 0.01
        m = HalfTruckModel()
        m.update(params)
        m.initialize(0.0, 2.0)
        m.state[:4] = phi
        worst = 0.0
        for t in np.arange(1, 201) * 0.01:
            m.advance(float(t))
            worst = max(worst, np.max(np.abs(m.state[:4] - phi * np.cos(freqs[j] * t))))
        assert worst < 1e-7 * 0.01, (j, worst)  # 1e-7 of the modal amplitude


@pytest.mark.parametrize("road", [1, 2, 3])
def test_indices_do_not_depend_on_the_communication_step(road):
    params = {**TABLE4_NONLINEAR, "road": road}
    one = run_model(params, 10.0).outputs()
    many = run_model(params, 10.0, steps=10000).outputs()
    for name in ("road_damage", "ride_rms", "vdv", "crest_factor", "max_defl_f",
                 "max_defl_r", "y_s"):
        assert many[name] == pytest.approx(one[name], rel=1e-9, abs=1e-15), name


def test_running_indices_follow_their_definitions_on_a_step_grid():
    m = HalfTruckModel()
    m.update({**TABLE4_NONLINEAR, "road": 2})
    m.initialize(0.0, 5.0)
    times = np.arange(1, 50001) * 1e-4
    out0 = m.outputs()
    samples = [out0]
    for t in times:
        m.advance(float(t))
        samples.append(m.outputs())
    t = np.concatenate(([0.0], times))
    ftf = np.array([s["F_tf"] for s in samples])
    ftr = np.array([s["F_tr"] for s in samples])
    a = np.array([s["a_s"] for s in samples])
    from scipy.integrate import simpson

    rd = simpson(ftf**4 + ftr**4, x=t) / 5.0
    rms = math.sqrt(simpson(a**2, x=t) / 5.0)
    final = samples[-1]
    assert final["road_damage"] == pytest.approx(rd, rel=1e-6)
    assert final["ride_rms"] == pytest.approx(rms, rel=1e-6)
    assert final["vdv"] == pytest.approx(simpson(a**4, x=t) ** 0.25, rel=1e-6)
    assert final["crest_factor"] == pytest.approx(np.max(np.abs(a)) / rms, rel=1e-6)
    defl = np.array([s["defl_f"] for s in samples])
    assert final["max_defl_f"] == pytest.approx(np.max(np.abs(defl)), rel=1e-9)


def test_rho_weights_the_rear_tyre_by_the_sampled_tyre_forces():
    """RD(rho) - RD(0) = rho * mean(F_tr^4), with F_tr from the sampled output, not the
    model's own quadrature."""
    rho = 2.5
    base = run_model({"road": 2, "rho": 0.0}, 5.0).outputs()["road_damage"]
    m = HalfTruckModel()
    m.update({"road": 2, "rho": rho})
    m.initialize(0.0, 5.0)
    times = np.arange(1, 50001) * 1e-4
    f_tr = [m.outputs()["F_tr"]]
    for t in times:
        m.advance(float(t))
        f_tr.append(m.outputs()["F_tr"])
    from scipy.integrate import simpson

    rear = simpson(np.asarray(f_tr) ** 4, x=np.concatenate(([0.0], times))) / 5.0
    assert rear > 0.1 * base  # the rear tyre carries a real share: the check has teeth
    assert m.outputs()["road_damage"] - base == pytest.approx(rho * rear, rel=1e-6)


def test_out_of_range_parameters_are_rejected_by_name():
    m = HalfTruckModel()
    for name, value in [("m_s", 0.0), ("I_s", -1.0), ("k_tf", 0.0), ("c_sf", -5.0),
                        ("k2", math.nan), ("V", math.inf), ("road", 7), ("solver_step", 0.5),
                        ("damping", 3), ("c_max", -1.0), ("G_gnd_f", math.nan),
                        # physical ranges: outside them a run silently gave zeros, ran out
                        # of memory or returned an infinite road damage
                        ("V", 1e-300), ("V", 1e300), ("solver_step", 1e-300),
                        ("road_dx", 1e-9), ("rho", 1e300), ("bump_height", -math.inf)]:
        with pytest.raises(ModelError, match=name):
            m.set(name, value)
    with pytest.raises(ModelError, match="unknown parameter"):
        m.set("mass", 1.0)
    problems = validate({**defaults(), "gravity": True, "k1": 0.0, "k2": 0.0})
    assert problems and "k1 and k2" in problems[0]


def test_divergence_is_an_error_not_garbage():
    m = HalfTruckModel()
    m.update({"k2": 1e18, "y_r": 0.5})
    m.initialize(0.0, 1.0)
    with pytest.raises(ModelError, match="non-finite"):
        m.advance(1.0)
    assert np.all(np.isfinite(m.state))
    assert m.time < 1.0


def test_snapshot_restores_the_run_exactly():
    m = run_model({**TABLE4_NONLINEAR, "road": 3}, 2.0)
    snap = json.loads(json.dumps(m.get_snapshot()))  # survives serialisation
    m.advance(6.0)
    expected = m.outputs()
    other = HalfTruckModel()
    other.set_snapshot(snap)
    other.advance(6.0)
    assert other.outputs() == expected


def test_compiled_and_plain_python_kernels_give_the_same_numbers():
    """numba and plain-Python backends of the one kernel source agree to the last bit.

    The plain path runs in a Python started with ``-I -S`` (no site-packages: no numpy, no
    numba), as it does in a host whose Python has no packages.
    """
    pytest.importorskip("numba", reason="numba is not installed: only one backend to compare")
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]);"
            "from halftruck_phys import HalfTruckModel, _jit;"
            "from halftruck_phys.parameters import TABLE4_NONLINEAR as T;"
            "out = {};"
            "cases = [{'road': r} for r in (1, 2, 3, 4)] + [{'road': 4, 'iso_class': 6,"
            " 'road_seed': 7, 'V': 25.0, 'gravity': True}, {'road': 1, 'y_r': 0.0, 'gravity': True,"
            " 'y_s0': -0.02, 'decay_interval': 0.002, 'decay_start': 0.1}];"
            "exec('for i, c in enumerate(cases):\\n m = HalfTruckModel(); m.update({**T, **c});"
            " m.initialize(0, 2.0); m.advance(2.0); out[i] = {k: float(v) for k, v in"
            " m.outputs().items()}');"
            "print(json.dumps({'backend': _jit.BACKEND, 'numpy': 'numpy' in sys.modules,"
            " 'out': out}))")
    src = str(Path(__file__).resolve().parents[1] / "fmu_src")
    jit = subprocess.run([sys.executable, "-c", code, src], capture_output=True, text=True,
                         check=True)
    plain = subprocess.run([sys.executable, "-I", "-S", "-c", code, src], capture_output=True,
                           text=True, check=True)
    jit, plain = json.loads(jit.stdout), json.loads(plain.stdout)
    assert jit["backend"] == "numba"
    assert plain["backend"] == "python" and plain["numpy"] is False
    assert jit["out"] == plain["out"]  # bit-identical
    assert jit["out"]["4"]["liftoff_r"] > 0  # the unilateral tyre's branch ran too
    assert jit["out"]["5"]["decay_peaks"] >= 2  # and the free-decay analysis


def test_allowed_ranges_print_as_they_are():
    from halftruck_phys.parameters import PARAM_BY_NAME, ParamSpec

    assert ParamSpec("x", 0.0, "m", "", lower=-math.inf).allowed() == "(-inf, inf) m"
    assert PARAM_BY_NAME["bump_height"].allowed() == "[-1, 1] m"
    assert PARAM_BY_NAME["road_seed"].allowed() == "[0, 2147483647]"
    assert PARAM_BY_NAME["road"].allowed() == ("1 (sine), 2 (bump), 3 (random), 4 (iso), "
                                               "5 (profile) or 6 (external)")
    assert PARAM_BY_NAME["damping"].allowed() == "0 (passive), 1 (external) or 2 (controlled)"


@pytest.mark.parametrize("name,value,needle", [
    ("k1", True, "is not a number"), ("road", True, "is not an integer"),
    ("road_seed", 1.5, "is not an integer"), ("gravity", 1, "is not true or false"),
    ("k1", "12x", "is not a number"), ("gravity", "maybe", "is not true or false"),
    ("road", "gravel", "is not an integer"),
])
def test_values_of_the_wrong_type_are_refused_by_name(name, value, needle):
    from halftruck_phys.parameters import PARAM_BY_NAME, ParameterError

    with pytest.raises(ParameterError, match=f"{name} = .*{needle}"):
        PARAM_BY_NAME[name].coerce(value)


def test_text_and_typed_values_are_coerced_by_kind():
    from halftruck_phys.parameters import PARAM_BY_NAME

    assert PARAM_BY_NAME["road"].coerce("bump") == 2
    assert PARAM_BY_NAME["road"].coerce(3) == 3
    assert PARAM_BY_NAME["gravity"].coerce("on") is True
    assert PARAM_BY_NAME["k1"].coerce(5) == 5.0 and isinstance(PARAM_BY_NAME["k1"].coerce(5),
                                                               float)


def test_fixed_parameters_cannot_change_during_aoutputs_of():
    m = HalfTruckModel()
    m.set("k1", 2e5)
    m.initialize(0.0, 1.0)
    with pytest.raises(ModelError, match="k1 is a fixed parameter"):
        m.set("k1", 3e5)
    assert m.params["k1"] == 2e5


def test_a_random_road_too_long_to_hold_is_refused():
    m = HalfTruckModel()
    m.update({"road": 3, "V": 70.0, "road_dx": 0.005})
    with pytest.raises(ModelError, match="road_dx"):
        m.initialize(0.0, 1e6)


@pytest.mark.parametrize("road", [{"road": 1}, {"road": 2, "bump_start": 0.5},
                                  {"road": 3, "road_seed": 4}, {"road": 4, "road_seed": 4}])
def test_a_cached_step_plan_gives_the_numbers_of_a_fresh_one(road):
    from halftruck_phys import model as model_module

    params = {**TABLE4_NONLINEAR, **road}
    model_module.clear_plan_cache()
    fresh = outputs_of(params)
    assert len(model_module._plans) == 1  # a 2-s run's table is worth keeping
    again = outputs_of(params)
    assert again == fresh  # bit for bit
    # Another road (speed, frequency) is another plan: its numbers are not the cached ones.
    other = outputs_of({**params, "V": params["V"] * 1.01, "omega": 41.5})
    model_module.clear_plan_cache()
    assert other == outputs_of({**params, "V": params["V"] * 1.01, "omega": 41.5})
    assert other["road_damage"] != fresh["road_damage"]


def test_the_step_plan_cache_is_bounded():
    from halftruck_phys import model as model_module

    model_module.clear_plan_cache()
    for i in range(model_module.PLAN_CACHE_ENTRIES + 5):
        outputs_of({**TABLE3_LINEAR, "road": 1, "omega": 40.0 + i}, 1.0)
    assert len(model_module._plans) == model_module.PLAN_CACHE_ENTRIES
    assert model_module._plan_floats[0] == sum(e[2] for e in model_module._plans.values())
    # A host stepping one solver step at a time makes small plans, which are not kept.
    model_module.clear_plan_cache()
    m = HalfTruckModel()
    m.update(TABLE3_LINEAR)
    m.initialize(0.0, 0.01)
    for k in range(1, 11):
        m.advance(k * 1e-3)
    assert not model_module._plans


def test_indices_alone_equal_those_among_all_outputs():
    m = HalfTruckModel()
    m.update({**TABLE4_NONLINEAR, "road": 1})
    m.initialize(0.0, 3.0)
    m.advance(3.0)
    alone = dict(m.indices())
    assert m.output("road_damage") == alone["road_damage"]
    full = m.outputs()
    assert {k: full[k] for k in alone} == alone
    m.advance(3.5)  # the state moved: nothing is served from before
    assert m.output("road_damage") != alone["road_damage"]


def test_the_kernels_parameter_tuple_holds_the_parameter_vector_up_to_the_air_springs():
    """integrate() reads the parameters through kernel._held, a literal tuple of the vector's
    entries before the air springs' blocks (which it reads from the vector itself): it must
    have every one of those, in order (a new parameter there needs a new entry)."""
    from halftruck_phys import kernel as K
    from halftruck_phys.parameters import defaults

    v = K.param_vector(defaults(), 0.01, 0.02, (40e3, 30e3), unilateral=True)
    assert len(v) == K.N_PARAMS == K.P_AIR_F + 2 * K.AIR_SIZE
    assert [float(x) for x in K._held(v)] == [float(x) for x in v][:K.P_AIR_F]
    # The static spring force it carries is the springs' own law at the static deflection.
    d = defaults()
    assert v[K.P_F0F] == d["k1"] * 0.01 + d["k2"] * 0.01 ** 3
    assert v[K.P_F0R] == d["k3"] * 0.02 + d["k4"] * 0.02 ** 3
