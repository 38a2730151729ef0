"""The Slotine-Li adaptive law (issue 16, part 3): NAME_base_regressor_sl,
NAME_adaptive_torque, NAME_default_adaptive, NAME_simulate_adaptive and
ctcgen.commands.simulate.simulate_adaptive.

Tolerances: the kernels against the numpy reference at 1e-10 (relative, verify's
measure); the base Slotine-Li regressor against M, C, G, u_f at RTOL; the closed loop's
figures as stated in each test (measured values in docs/control.md)."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.simulate import simulate_adaptive
from ctcgen.commands.simulation.figures import ESTIMATE_NAMED, estimates_figure, plot_estimates
from ctcgen.commands.simulation.results import AdaptiveResult
from ctcgen.commands.simulation.summary import (
    ESTIMATE_FLOOR,
    estimate_changes,
    estimate_errors,
    estimate_scale,
)
from ctcgen.control.adaptive import (
    Adaptive,
    damping,
    law,
    lyapunov,
    reference_motion,
    reference_torque,
)
from ctcgen.model.reference import NumericReference

from helpers import ROOT, RTOL, numbers_only_cflags, require

DP = ROOT / "examples" / "double_pendulum.yaml"


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """The builds made here (rrbot, the scenarios' plants) compile at numbers_only_cflags:
    these tests check numbers and convergence, not speed (the same IEEE results as the
    default flags, which conftest's ``built`` kernels keep)."""
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags(
        "rrbot", *(f"{n}_plant" for n in ("pendulum", "double_pendulum", "arm3", "rrbot"))))


def _states(k, n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-2, 2, (n, k.nq)) for _ in range(5)]


@pytest.mark.parametrize("name", ["double_pendulum", "arm3"])
def test_base_regressor_sl_is_m_c_g_and_friction_on_the_base_parameters(built, name) -> None:
    k = built(name)
    q, qd, qd_r, qdd_r, _ = _states(k, 50)
    Yb = k.base_regressor_sl(q, qd, qd_r, qdd_r)
    pi_b = k.base_parameters.to_base(k.default_params)
    want = (np.einsum("nij,nj->ni", k.mass_matrix(q), qdd_r)
            + np.einsum("nij,nj->ni", k.coriolis_matrix(q, qd), qd_r)
            + k.gravity_vector(q) - k.friction_force(qd))
    np.testing.assert_allclose(Yb @ pi_b if Yb.ndim == 2 else np.einsum("nib,b->ni", Yb, pi_b),
                               want, rtol=RTOL, atol=RTOL * np.max(np.abs(want)))
    # the base columns of the full Slotine-Li regressor
    cols = list(k.base_parameters.columns)
    np.testing.assert_array_equal(Yb, k.regressor_sl(q, qd, qd_r, qdd_r)[:, :, cols])


@pytest.mark.parametrize("name", ["double_pendulum", "arm3"])
def test_verify_rows_of_the_adaptive_law(built, name) -> None:
    """ctcgen verify's rows: adaptive_torque (u and pi_hat_dot) and base_regressor_sl
    against the numpy Newton-Euler reference, default_adaptive against the settings
    recomputed from that reference, each at 1e-10."""
    from ctcgen.commands.verify import verify

    k = built(name)
    desc = ctcgen.load_description(ROOT / "examples" / f"{name}.yaml")
    report = verify(k, desc, n=200, policy="numeric")
    for fn in ("base_regressor_sl", "adaptive_torque", "default_adaptive"):
        assert report.errors[fn] <= 1e-10, (fn, report.errors[fn])


def test_adaptive_torque_single_batch_reference_and_projection(built) -> None:
    k = built("arm3")
    a = k.default_adaptive()
    nb = k.sizes["nb"]
    q, qd, q_ref, qd_ref, qdd_ref = _states(k, 20, seed=3)
    rng = np.random.default_rng(4)
    pi_hat = k.base_parameters.to_base(k.default_params) * rng.uniform(0.5, 1.5, (20, nb))
    # put some estimates on their lower bound (0), where the projection may act
    bounded = np.flatnonzero(a.lower == 0.0)
    assert bounded.size > 0
    pi_hat[:10, bounded] = 0.0
    u, rate = k.adaptive_torque(a, q, qd, q_ref, qd_ref, qdd_ref, pi_hat)
    assert u.shape == (20, k.nq) and rate.shape == (20, nb)
    ref = NumericReference(ctcgen.load_description(ROOT / "examples" / "arm3.yaml"))
    u_ref, rate_ref = reference_torque(ref, a, q, qd, q_ref, qd_ref, qdd_ref, pi_hat)
    np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(u_ref)))
    np.testing.assert_allclose(rate, rate_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(rate_ref)))
    # the projection: no rate below a bound the estimate sits on, the others untouched
    s, qd_r, qdd_r = reference_motion(a.lam, q, qd, q_ref, qd_ref, qdd_ref)
    raw = -a.gamma * np.einsum("nib,ni->nb", k.base_regressor_sl(q, qd, qd_r, qdd_r), s)
    at = np.zeros_like(raw, dtype=bool)
    at[:10, bounded] = True
    assert np.any(at & (raw < 0)), "no case where the projection acts"
    assert np.all(rate[at & (raw < 0)] == 0.0)
    free = ~(at & (raw < 0))
    np.testing.assert_allclose(rate[free], raw[free], rtol=1e-12, atol=1e-14 * np.max(np.abs(raw)))
    # one state at a time: the same numbers as the batch
    u1, rate1 = k.adaptive_torque(a, q[0], qd[0], q_ref[0], qd_ref[0], qdd_ref[0], pi_hat[0])
    np.testing.assert_array_equal(u1, u[0])
    np.testing.assert_array_equal(rate1, rate[0])
    with pytest.raises(ValueError, match="pi_hat must have shape"):
        k.adaptive_torque(a, q[0], qd[0], q_ref[0], qd_ref[0], qdd_ref[0], pi_hat[0, :-1])
    with pytest.raises(TypeError, match="adaptive must be an Adaptive"):
        k.adaptive_torque((1, 2), q[0], qd[0], q_ref[0], qd_ref[0], qdd_ref[0], pi_hat[0])


def test_settings_are_the_plain_law_gains_for_a_constant_inertia(built, tmp_path) -> None:
    """lam = w0 = P / t_s and kd = lam (K_D = lam M): with M constant (the pendulum) and Gamma = 0
    the law is the computed-torque law with kp = w0^2, kv = 2 w0, so a step settles as
    the plain law's does (1 s to 2 %)."""
    k = built("pendulum")
    a = k.default_adaptive()
    g = k.default_gains()
    np.testing.assert_allclose(a.lam ** 2, g.kp, rtol=1e-15)
    np.testing.assert_allclose(2 * a.lam, g.kv, rtol=1e-15)
    np.testing.assert_array_equal(a.kd, a.lam)
    frozen = Adaptive(a.lam, a.kd, np.zeros_like(a.gamma), a.lower, a.upper)
    text = ("horizon: 3.0\ncontrol_rate: continuous\n"
            "reference: [{joint: hinge, steps: [{t: 0.5, q: 1.0}]}]\n")
    path = ROOT / "examples" / "pendulum.yaml"
    sc = _write(tmp_path / "pendulum_step.yaml", text)
    plain = ctcgen.simulate(k, sc, description=path)
    adaptive = simulate_adaptive(k, sc, description=path, adaptive=frozen)
    t_plain = plain.summary[0].steps[0].settling_time
    t_adaptive = adaptive.summary[0].steps[0].settling_time
    assert abs(t_plain - 1.0) < 2e-3 and abs(t_adaptive - t_plain) < 1e-6
    np.testing.assert_allclose(adaptive.q, plain.q, atol=1e-9)


def _spd(rng: np.random.Generator, n: int, nq: int) -> np.ndarray:
    """n random symmetric positive definite nq x nq matrices."""
    A = rng.normal(size=(n, nq, nq))
    return np.einsum("nij,nkj->nik", A, A) + 0.1 * np.eye(nq)


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def heavier(built, tmp_path_factory):
    """The double pendulum, a plant 30 % heavier (both links' mass and inertia), on a
    persistently exciting trajectory (ctcgen excite, one start), continuous control with
    RK4 at dt = 0.25 ms for 60 s (15 periods of 4 s)."""
    from ctcgen.commands.excite import excite

    k = built("double_pendulum")
    desc = ctcgen.load_description(DP)
    exc = excite(desc, kernel=k, restarts=1, seed=0, periods=5, duration=20.0)
    base = tmp_path_factory.mktemp("adaptive")
    text = exc.scenario_text(base / "excite.yaml")
    text = re.sub(r"(?m)^horizon: .*$", "horizon: 60.0", text)
    text = re.sub(r"(?m)^dt: .*$", "dt: 0.00025", text)
    text = re.sub(r"(?m)^control_rate: .*$", "control_rate: continuous", text)
    text = re.sub(r"(?m)^robot: .*$", f"robot: {DP.as_posix()!r}", text)
    text += "plant:\n  links: {upper: {mass_scale: 1.3}, lower: {mass_scale: 1.3}}\n"
    sc = _write(base / "heavier.yaml", text)
    adaptive = simulate_adaptive(k, sc, description=DP, plant_dir=base / "plants")
    plain = ctcgen.simulate(k, sc, description=DP, plant_dir=base / "plants")
    return k, desc, adaptive, plain, base


def test_adaptive_law_on_a_heavier_plant_tracks_and_identifies(heavier) -> None:
    """The issue's test: the tracking error goes to zero (RMS over the last quarter at
    least 100 times below the plain law's) and the estimates converge to the plant's
    base parameters (each within 2 % of its scale at the end: estimate_errors), which
    differ from the model's by up to 23 %. Measured with K_D(q) = lam M(q): the ten
    inertial parameters within 4.6e-3 (median 1.3e-4), the friction and armature
    estimates (exact at the start) drift in the transient and come back more slowly,
    viscous_shoulder last at 1.2e-2 (with the former diagonal k_d = lam max M_ii all
    ended within 1.1e-3)."""
    k, desc, adaptive, plain, _ = heavier
    n = len(adaptive.t)
    last = slice(3 * n // 4, None)
    rms_a = np.sqrt(np.mean((adaptive.q - adaptive.q_ref)[last] ** 2))
    rms_p = np.sqrt(np.mean((plain.q - plain.q_ref)[last] ** 2))
    assert rms_p >= 100 * rms_a, (rms_p, rms_a)
    # the plant's base parameters: the model's base map on the plant's pi
    from ctcgen.commands.scenario import plant_description
    from ctcgen.model.recursive import RecursiveFormulation

    pdesc = plant_description(desc, adaptive.scenario.plant)
    pi_plant = k.base_parameters.to_base(RecursiveFormulation.of(pdesc).parameters())
    np.testing.assert_allclose(adaptive.pi_plant, pi_plant, rtol=1e-12, atol=1e-15)
    model = k.base_parameters.to_base(k.default_params)
    assert np.max(np.abs(pi_plant - model)) > 0.1 * np.max(np.abs(model))
    err = estimate_errors(adaptive)
    assert np.max(err[0]) > 0.2  # the model's values, 30 % off in the heavy parameters
    assert np.max(err[-1]) < 2e-2, dict(zip(adaptive.base_names, err[-1]))
    lines = adaptive.summary_lines()
    assert any(line.startswith("estimates (11 base parameters) against the plant's") for line
               in lines)


def test_the_estimates_plot(heavier) -> None:
    require("matplotlib")
    _, _, adaptive, _, base = heavier
    fig = estimates_figure(adaptive)
    labels = [ax.get_label() for ax in fig.axes]
    assert labels == ["estimates", "estimate errors"]
    assert len(fig.axes[1].get_lines()) == 11
    out = base / "estimates.png"
    plot_estimates(adaptive, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _many_estimates(nb: int = 60, seed: int = 3) -> AdaptiveResult:
    """A synthetic adaptive result with nb base parameters: magnitudes over four decades,
    some exactly 0 and some roundoff in the plant (the Kinova's -1.08e-19 and 6.98e-16),
    the initial estimates 20 % off (roundoff stays roundoff), decaying to the plant's."""
    from ctcgen.commands.scenario import PlantSpec, Scenario

    rng = np.random.default_rng(seed)
    pi = rng.choice([-1.0, 1.0], nb) * 10.0 ** rng.uniform(-3, 1, nb)
    pi[:4] = [0.0, -1.08e-19, 6.98e-16, 0.0]
    g = 10.0 ** rng.uniform(-2, 4, nb)
    t = np.linspace(0.0, 2.0, 201)
    decay = np.exp(-2.0 * t)[:, None] * (1.0 + 0.5 * np.sin(7 * t)[:, None])
    start = 0.8 * pi
    start[:4] += [0.0, 3e-19, -2e-16, 0.0]
    pi_hat = pi + (start - pi) * decay
    pi_hat[:, 0] = 0.05 * np.sin(3 * t)  # an estimate that moves off an exact zero
    pi_hat[:, 1] += 0.01 * (1.0 - np.exp(-3.0 * t))  # and one off roundoff (the Kinova's)
    z = np.zeros((len(t), 1))
    sc = Scenario(horizon=2.0, dt=0.01, control_every=1, integrator="rk4", q0=(0.0,),
                  qd0=(0.0,), trajectories=(), disturbances=(), saturation=False,
                  plant=PlantSpec())
    return AdaptiveResult(t, z, z, z, z, z, z, z, ("j",), sc, law="adaptive",
                          pi_hat=pi_hat, base_names=tuple(f"p{k}" for k in range(nb)),
                          pi_plant=pi, sensitivity=g)


def test_estimates_are_measured_on_their_physical_scale() -> None:
    """The scale of a base parameter is max(|pi_b|, floor_b), floor_b the value whose
    effect on the efforts (sqrt(g_b) |pi_b|) is 1 % of the largest effect: roundoff values
    are measured on that floor, not on themselves (the old "pi_hat / |pi_hat(0)|" gave
    1e16), and the relative errors do not change when a parameter's unit does (pi_b -> c
    pi_b, g_b -> g_b / c^2), which a floor of 1 % of max |pi| (mixing kg, kg m and
    kg m^2) does not satisfy."""
    r = _many_estimates()
    pi, g = r.pi_plant, r.sensitivity
    effect = ESTIMATE_FLOOR * np.max(np.sqrt(g) * np.abs(pi))
    floor = effect / np.sqrt(g)
    scale = estimate_scale(pi, g)
    np.testing.assert_allclose(scale, np.maximum(np.abs(pi), floor), rtol=1e-15)
    assert np.all(scale[:4] == floor[:4])  # zero and roundoff: the floor
    err = estimate_errors(r)
    np.testing.assert_allclose(err, np.abs(r.pi_hat - pi) / scale, rtol=1e-15)
    assert np.max(err[:, 2:4]) < 1e-12  # roundoff errors are roundoff on their scale
    c = 10.0 ** np.arange(-3, 3, dtype=float).repeat(10)  # change the units
    rescaled = dataclasses.replace(r, pi_hat=r.pi_hat * c, pi_plant=pi * c,
                                   sensitivity=g / c ** 2)
    np.testing.assert_allclose(estimate_errors(rescaled), err, rtol=1e-12)
    # without a sensitivity: 1 % of the largest |pi_b|
    np.testing.assert_allclose(estimate_scale(pi), np.maximum(np.abs(pi),
                                                               1e-2 * np.max(np.abs(pi))))


def test_estimates_plot_of_many_parameters_is_readable() -> None:
    """60 base parameters: each panel shows the spread (min to max, 10th to 90th
    percentile, median) and names the 5 largest at the end; every plotted value is the
    change or error on the parameter's scale, bounded (no 1e16 from roundoff starts)."""
    require("matplotlib")
    r = _many_estimates()
    fig = estimates_figure(r)
    est, errs = fig.axes
    assert [est.get_label(), errs.get_label()] == ["estimates", "estimate errors"]
    changes = estimate_changes(r)
    assert np.max(np.abs(changes)) < 10  # 20 % of |pi_b|; p0 and p1 on their floor
    start = np.abs(r.pi_hat[0])
    old = r.pi_hat / np.where(start > 0, start, 1.0)  # the former "pi_hat / |pi_hat(0)|"
    assert np.max(np.abs(old)) > 1e15
    final = estimate_errors(r)[-1]
    for ax, values in ((est, changes[-1]), (errs, final)):
        named = [ln.get_label() for ln in ax.get_lines() if ln.get_label() != "median"]
        expected = [f"p{k}" for k in np.argsort(-np.abs(values), kind="stable")[:ESTIMATE_NAMED]]
        assert named == expected
        assert [ln.get_gid() for ln in ax.get_lines()].count("median") == 1
        assert {c.get_gid() for c in ax.collections} == {"range", "band"}
        for ln in ax.get_lines():
            assert np.all(np.isfinite(ln.get_ydata()))
    lo, hi = est.get_ylim()
    assert -10 < lo < hi < 10
    # the plant unknown: one panel, the changes on the scale of the initial estimates
    alone = dataclasses.replace(r, pi_plant=None)
    (only,) = estimates_figure(alone).axes
    assert only.get_label() == "estimates"
    assert np.max(np.abs(estimate_changes(alone))) < 1e3  # roundoff starts: on the floor


def test_lyapunov_function_decreases_in_the_ideal_continuous_loop(built, tmp_path) -> None:
    """V = s^T M s / 2 + pi_tilde^T Gamma^-1 pi_tilde / 2 on the double pendulum and a
    plant 30 % heavier with viscous friction only (its Coulomb friction set to 0),
    integrated by SciPy (DOP853, rtol 1e-11) with the reference evaluated exactly at
    every time (not held over a step as in the C loop). Conditions: no projection
    (unbounded box), and the Coulomb estimates held at 0 (gamma 0; the plant's value):
    adapted, their sign(qd) column would make the loop discontinuous at qd = 0. V never
    increases (by more than 1e-9 V(0) between samples) and V(T) - V(0) = -integral of
    s^T K_D s within 1e-6 V(0)."""
    from scipy.integrate import solve_ivp

    from ctcgen.commands.scenario import load_scenario
    from ctcgen.commands.simulate import build_plant

    k = built("double_pendulum")
    desc = ctcgen.load_description(DP)
    sc = load_scenario(_write(tmp_path / "sc.yaml", (
        "horizon: 4.0\nreference:\n"
        "  - {joint: shoulder, fourier: {period: 4.0, a: [0.8, -0.3], b: [0.2, 0.4]}}\n"
        "  - {joint: elbow, fourier: {period: 4.0, a: [-0.5, 0.6], b: [0.3, -0.2]}}\n"
        "plant:\n  links: {upper: {mass_scale: 1.3}, lower: {mass_scale: 1.3}}\n"
        "  joints: {shoulder: {coulomb: 0}, elbow: {coulomb: 0}}\n")), desc)
    plant = build_plant(desc, sc, k, tmp_path / "plants")
    a0 = k.default_adaptive()
    coulomb = np.array([n.startswith("coulomb_") for n in k.base_parameters.base_names])
    assert coulomb.sum() == 2
    a = Adaptive(a0.lam, a0.kd, np.where(coulomb, 0.0, a0.gamma),
                 np.full_like(a0.lower, -np.inf), a0.upper)
    nq, nb = k.nq, k.sizes["nb"]
    pi_plant = k.base_parameters.to_base(plant.default_params)
    assert np.all(pi_plant[coulomb] == 0.0)
    pi_hat0 = np.where(coulomb, 0.0, k.base_parameters.to_base(k.default_params))

    def reference(t: float):
        out = np.zeros((3, nq))
        for tr in sc.trajectories:
            out[:, tr.joint] = [x[0] for x in tr.sample(np.array([t]), 0.0)]
        return out[0], out[1], out[2]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd, ph = y[:nq], y[nq:2 * nq], y[2 * nq:2 * nq + nb]
        r, rd, rdd = reference(t)
        u, rate = k.adaptive_torque(a, q, qd, r, rd, rdd, ph)
        s = (qd - rd) + a.lam * (q - r)
        kds = damping(a.kd, k.mass_matrix(q), s)  # K_D(q) s, on the model's M
        return np.concatenate([qd, plant.forward_dynamics(q, qd, u), rate, [s @ kds]])

    r0, rd0, _ = reference(0.0)
    y0 = np.concatenate([r0 + 0.05, rd0, pi_hat0, [0.0]])
    times = np.linspace(0.0, sc.horizon, 401)
    sol = solve_ivp(rhs, (0.0, sc.horizon), y0, method="DOP853", rtol=1e-11, atol=1e-12,
                    t_eval=times)
    assert sol.success
    q, qd, ph = sol.y[:nq].T, sol.y[nq:2 * nq].T, sol.y[2 * nq:2 * nq + nb].T
    refs = np.array([np.concatenate(reference(t)[:2]) for t in times])
    s = (qd - refs[:, nq:]) + a.lam * (q - refs[:, :nq])
    V = lyapunov(plant.mass_matrix(q), s, ph - pi_plant, a.gamma)
    assert np.all(np.diff(V) <= 1e-9 * V[0]), np.max(np.diff(V))
    assert V[-1] < 0.7 * V[0]  # it does decrease (measured 0.56)
    dissipated = sol.y[-1, -1]
    assert abs((V[-1] - V[0]) + dissipated) <= 1e-6 * V[0], (V[-1] - V[0], -dissipated)

    # The C loop integrates the same ODE (continuous control, RK4: pi_hat with the state)
    # where holding the reference over a step is exact: a constant reference, 1 s from
    # an offset, against SciPy; the difference falls as dt^4 (measured: 3.6e-7 relative
    # at 1 ms, 2.2e-8 at 0.5 ms).
    target = np.array([0.3, -0.2])

    def held(t: float, y: np.ndarray) -> np.ndarray:
        q, qd, ph = y[:nq], y[nq:2 * nq], y[2 * nq:]
        u, rate = k.adaptive_torque(a, q, qd, target, np.zeros(nq), np.zeros(nq), ph)
        return np.concatenate([qd, plant.forward_dynamics(q, qd, u), rate])

    ref = solve_ivp(held, (0.0, 1.0), np.concatenate([np.zeros(2 * nq), pi_hat0]),
                    method="DOP853", rtol=1e-12, atol=1e-13, t_eval=[1.0]).y[:, -1]
    assert np.max(np.abs(ref[2 * nq:] - pi_hat0)) > 1e-2  # the estimates did move
    errors = []
    for n in (1000, 2000):
        hold = np.tile(target, (n + 1, 1))
        zero = np.zeros_like(hold)
        _, qc, qdc, _, phc = k.simulate_adaptive(a, np.zeros(nq), np.zeros(nq), pi_hat0, hold,
                                                 zero, zero, dt=1.0 / n, control_every=0,
                                                 integrator="rk4", plant=plant)
        y = np.concatenate([qc[-1], qdc[-1], phc[-1]])
        errors.append(np.max(np.abs(y - ref) / (np.abs(ref) + 1e-3)))
    assert errors[0] < 1e-6 and errors[1] < errors[0] / 10, errors


def test_zero_order_hold_updates_the_estimates_at_the_control_rate(heavier) -> None:
    """At 250 Hz (every 16 steps of 0.25 ms) the C loop updates pi_hat by one Euler step
    of the control period, pi_hat += T pi_hat_dot (then the box), from the estimate and
    state at the update: pi_hat is constant between updates."""
    k, desc, _, _, base = heavier
    from ctcgen.commands.scenario import load_scenario

    sc = load_scenario(base / "heavier.yaml", desc)
    sc = dataclasses.replace(sc, horizon=0.5, control_every=16)
    res = simulate_adaptive(k, sc, description=DP, plant_dir=base / "plants")
    a = k.adaptive_settings(sc.settling_time)
    ph, T = res.pi_hat, 16 * sc.dt
    for j in range(0, 64, 16):
        assert np.all(ph[j + 1:j + 16] == ph[j + 1])
        u, rate = k.adaptive_torque(a, res.q[j], res.qd[j], res.q_ref[j], res.qd_ref[j],
                                    res.qdd_ref[j], ph[j])
        np.testing.assert_array_equal(res.u[j], u)
        np.testing.assert_allclose(ph[j + 1], np.clip(ph[j] + T * rate, a.lower, a.upper),
                                   rtol=1e-15, atol=1e-18)


def test_scenario_adaptation_key(built, tmp_path) -> None:
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.core.errors import DescriptionError

    k = built("pendulum")
    desc = ctcgen.load_description(ROOT / "examples" / "pendulum.yaml")
    sc = load_scenario(_write(tmp_path / "a.yaml", "horizon: 1.0\ncontroller: {adaptation: 0.2}\n"),
                       desc)
    assert sc.adaptation == 0.2 and sc.settling_time is None
    a = k.adaptive_settings(None, sc.adaptation)
    np.testing.assert_allclose(a.gamma, 0.4 * k.default_adaptive().gamma, rtol=1e-14)
    with pytest.raises(DescriptionError, match=r"a.yaml:2:26: controller.adaptation: must be >= 0"):
        load_scenario(_write(tmp_path / "a.yaml", "horizon: 1.0\ncontroller: {adaptation: -1}\n"),
                      desc)


def test_numpy_law_matches_its_equations() -> None:
    """ctcgen.control.adaptive.law is u = Yb pi_hat - K_D(q) s, K_D = D M D with D =
    diag(sqrt(kd)), rate = -Gamma Yb^T s (projected)."""
    rng = np.random.default_rng(0)
    Yb, s, ph = rng.normal(size=(3, 2, 4)), rng.normal(size=(3, 2)), rng.normal(size=(3, 4))
    M = _spd(rng, 3, 2)
    a = Adaptive(np.ones(2), np.array([2.0, 3.0]), np.array([1.0, 0.5, 0.0, 2.0]),
                 np.full(4, -np.inf), np.full(4, np.inf))
    u, rate = law(a, Yb, M, s, ph)
    D = np.diag(np.sqrt(a.kd))
    for n in range(3):
        np.testing.assert_allclose(u[n], Yb[n] @ ph[n] - D @ M[n] @ D @ s[n], rtol=1e-14)
        np.testing.assert_allclose(rate[n], -a.gamma * (Yb[n].T @ s[n]), rtol=1e-14)


def test_numpy_law_leak_is_e_modification() -> None:
    """With a leak: rate = -Gamma Yb^T s - eps(s) L (pi_hat - nominal), eps = max |s_i| /
    lam_i, then projected; leak None is the plain law."""
    from ctcgen.control.adaptive import error_size

    rng = np.random.default_rng(1)
    Yb, s, ph = rng.normal(size=(3, 2, 4)), rng.normal(size=(3, 2)), rng.normal(size=(3, 4))
    lam = np.array([2.0, 5.0])
    leak, nominal = np.array([0.5, 0.0, 2.0, 1.0]), rng.normal(size=4)
    a = Adaptive(lam, np.array([2.0, 3.0]), np.array([1.0, 0.5, 0.0, 2.0]),
                 np.full(4, -np.inf), np.full(4, np.inf), leak, nominal)
    M = np.broadcast_to(np.diag([1.0, 1.0]), (3, 2, 2))  # K_D = diag(kd)
    u, rate = law(a, Yb, M, s, ph)
    for n in range(3):
        eps = max(abs(s[n, 0]) / 2.0, abs(s[n, 1]) / 5.0)
        assert error_size(lam, s[n]) == eps
        np.testing.assert_allclose(rate[n], -a.gamma * (Yb[n].T @ s[n])
                                   - eps * leak * (ph[n] - nominal), rtol=1e-14)
        np.testing.assert_allclose(u[n], Yb[n] @ ph[n] - a.kd * s[n], rtol=1e-14)
    plain = dataclasses.replace(a, leak=None, nominal=None)
    np.testing.assert_allclose(law(plain, Yb, M, s, ph)[1],
                               -a.gamma * np.einsum("nib,ni->nb", Yb, s),
                               rtol=1e-14)


def test_kernel_leak_against_the_reference(built) -> None:
    """NAME_adaptive_torque's leak against the numpy reference at 1e-10, on arm3 with a
    leak (leakage 5) and estimates away from the nominal values; the kernel's settings
    carry the leak rates and the description's base parameters as nominal."""
    k = built("arm3")
    a = k.adaptive_settings(leakage=5.0)
    leak, nominal = a.leak_terms()
    pi_b = k.base_parameters.to_base(k.default_params)
    np.testing.assert_array_equal(nominal, pi_b)
    np.testing.assert_allclose(leak[a.gamma > 0], 5.0 * 0.5 * np.mean(a.lam), rtol=1e-14)
    np.testing.assert_array_equal(k.default_adaptive().leak_terms()[0], 0.0)  # the default
    q, qd, q_ref, qd_ref, qdd_ref = _states(k, 20, seed=5)
    pi_hat = pi_b * np.random.default_rng(6).uniform(0.5, 1.5, (20, pi_b.size))
    u, rate = k.adaptive_torque(a, q, qd, q_ref, qd_ref, qdd_ref, pi_hat)
    ref = NumericReference(ctcgen.load_description(ROOT / "examples" / "arm3.yaml"))
    u_ref, rate_ref = reference_torque(ref, a, q, qd, q_ref, qd_ref, qdd_ref, pi_hat)
    np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(u_ref)))
    np.testing.assert_allclose(rate, rate_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(rate_ref)))
    _, plain = k.adaptive_torque(k.adaptive_settings(leakage=0.0), q, qd, q_ref, qd_ref,
                                 qdd_ref, pi_hat)
    assert np.max(np.abs(rate - plain)) > 1e-3 * np.max(np.abs(plain))  # the leak acts


def test_leak_holds_the_estimates_through_a_step(built) -> None:
    """The double pendulum's default step scenario (0.5 rad on both joints at 0.5 s,
    plant = model, pi_hat starts exact): without a leak the estimates end 40 (relative,
    estimate_errors, the largest) off and the elbow overshoots by 9.9 %; with leakage
    10 they end within 0.25 of that (measured 6.9, with K_D(q) = lam M(q)), the overshoot
    below 2 % (0.66 %), and both joints settle
    within 1.5 times their settling times (0.78 s of 0.8, 0.89 s of 0.6; without the
    leak the elbow takes 1.25 s) with a final error below 5e-3 rad (2.7e-3): tracking
    still converges."""
    from ctcgen.commands.scenario import default_scenario

    k = built("double_pendulum")
    desc = ctcgen.load_description(DP)
    sc = default_scenario(desc)
    plain = simulate_adaptive(k, dataclasses.replace(sc, leakage=0.0), description=DP)
    leaky = simulate_adaptive(k, dataclasses.replace(sc, leakage=10.0), description=DP)
    e_plain, e_leaky = estimate_errors(plain), estimate_errors(leaky)
    assert np.max(e_plain[0]) == 0.0 and np.max(e_plain[-1]) > 20
    assert np.max(e_leaky[-1]) < 0.25 * np.max(e_plain[-1])  # measured 0.17
    assert np.max(e_leaky) < 0.6 * np.max(e_plain)  # the largest during the run: 0.50
    assert max(j.steps[0].overshoot for j in plain.summary) > 9.0
    assert max(j.steps[0].overshoot for j in leaky.summary) < 2.0
    for j, t_s in zip(leaky.summary, desc.controller.settling_time, strict=True):
        assert j.steps[0].settling_time < 1.5 * t_s
    assert np.max(np.abs(leaky.q[-1] - leaky.q_ref[-1])) < 5e-3


def test_a_weak_leak_keeps_convergence_on_an_excitation_trajectory(heavier) -> None:
    """The heavier plant on the excitation trajectory with leakage 0.1: the estimates
    still converge within 2e-2 (measured 1.5e-2; 1.2e-2 without a leak) and tracking
    keeps its floor."""
    k, desc, adaptive, _, base = heavier
    from ctcgen.commands.scenario import load_scenario

    sc = dataclasses.replace(load_scenario(base / "heavier.yaml", desc), leakage=0.1)
    res = simulate_adaptive(k, sc, description=DP, plant_dir=base / "plants")
    assert np.max(estimate_errors(res)[-1]) < 2e-2
    n = len(res.t)
    rms = np.sqrt(np.mean((res.q - res.q_ref)[3 * n // 4:] ** 2))
    rms0 = np.sqrt(np.mean((adaptive.q - adaptive.q_ref)[3 * n // 4:] ** 2))
    assert rms < 1.1 * rms0, (rms, rms0)


def test_scenario_leakage_key(built, tmp_path) -> None:
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.core.errors import DescriptionError

    k = built("pendulum")
    desc = ctcgen.load_description(ROOT / "examples" / "pendulum.yaml")
    sc = load_scenario(_write(tmp_path / "l.yaml", "horizon: 1.0\ncontroller: {leakage: 3}\n"),
                       desc)
    assert sc.leakage == 3.0 and sc.adaptation is None
    a = k.adaptive_settings(None, sc.adaptation, sc.leakage)
    np.testing.assert_allclose(a.leak_terms()[0], np.full(a.gamma.shape, 1.5 * a.lam[0]),
                               rtol=1e-14)
    for bad, problem in (("-1", "must be >= 0"), ("fast", "")):
        with pytest.raises(DescriptionError, match=r"l.yaml:2:23: controller.leakage: " + problem):
            load_scenario(_write(tmp_path / "l.yaml",
                                 f"horizon: 1.0\ncontroller: {{leakage: {bad}}}\n"), desc)
    assert sc.gamma == "states"
    sc = load_scenario(_write(tmp_path / "g.yaml",
                              "horizon: 1.0\ncontroller: {gamma: reference}\n"), desc)
    assert sc.gamma == "reference"
    with pytest.raises(DescriptionError, match=r"g.yaml:2:21: controller.gamma: expected "
                                               r"states or reference, got 'fast'; write"):
        load_scenario(_write(tmp_path / "g.yaml", "horizon: 1.0\ncontroller: {gamma: fast}\n"),
                      desc)


def test_excitation_rates_of_a_diagonal_design() -> None:
    """ctcgen.control.adaptive.excitation: with orthogonal columns A = Gamma W is diagonal and
    each rate is gamma_b w_bb exactly; a column that is zero along the reference is
    unexcited (rate 0), and so is a parameter whose column is a combination of others
    (a direction of rate 0 it takes part in)."""
    from ctcgen.control.adaptive import excitation

    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    Y = np.zeros((t.size, 2, 4))
    Y[:, 0, 0], Y[:, 0, 1], Y[:, 1, 2] = np.sin(t), np.cos(3 * t), 2 * np.sin(2 * t)
    a = Adaptive(np.ones(2), np.array([2.0, 4.0]), np.array([1.0, 3.0, 0.5, 1.0]),
                 np.full(4, -np.inf), np.full(4, np.inf))
    eye = np.broadcast_to(np.eye(2), (t.size, 2, 2))  # M = 1: K_D = diag(kd)
    ex = excitation(a, Y, eye)
    want = np.array([1.0 * 0.5 / 2, 3.0 * 0.5 / 2, 0.5 * 2.0 / 4, 0.0])
    np.testing.assert_allclose(ex.rate, want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ex.e_folds(10.0), 10 * want, rtol=1e-12, atol=1e-15)
    Y[:, 1, 3] = Y[:, 1, 2]  # columns 2 and 3 equal: only their sum is excited
    ex = excitation(a, Y, eye)
    assert ex.rate[2] == 0.0 and ex.rate[3] == 0.0 and np.all(ex.rate[:2] > 0)
    assert np.sum(ex.eigenvalues == 0.0) == 1


RRBOT = ROOT / "examples" / "rrbot.urdf"


def test_excitation_predicts_which_estimates_converge_on_rrbot(tmp_path) -> None:
    """rrbot (a URDF the adaptive tests did not use): the shoulder swings (two
    harmonics), the elbow holds 0.5 rad; the plant's links are 1.2 x heavier and its
    elbow's viscous friction doubled. ctcgen.control.adaptive.excitation along the reference
    ranks the base parameters: those that start off (by 17 %, relative,
    estimate_errors) and that it gives rate T >= 4 end at most a quarter as far off
    (measured with K_D(q) = lam M(q): 0.167 -> 0.018 at rate T 5.0, 0.167 -> 0.0088 at
    6.2), and the elbow's viscous friction, whose column qd_elbow is zero along the
    reference (rate 0), keeps at least half its starting error (0.50 -> 0.52). The decay
    is slower than exp(-rate T): the parameters that the reference leaves unexcited
    drift on the closed loop's tracking errors (armature_elbow ends 1.0 off) and slow
    the others."""
    from ctcgen.control.adaptive import excitation

    k = ctcgen.load(ctcgen.build(RRBOT, tmp_path / "rrbot").out_dir)
    desc = ctcgen.load_description(RRBOT)
    heavy = ", ".join(f"{lk.name}: {{mass_scale: 1.2}}" for lk in desc.links if lk.mass > 0)
    sc = _write(tmp_path / "rrbot.yaml", (
        "horizon: 30.0\ndt: 0.0005\ncontrol_rate: continuous\ninitial: {q: [0.0, 0.5]}\n"
        "reference:\n"
        "  - {joint: shoulder,\n"
        "     fourier: {period: 3.0, offset: 0.0, a: [0.9, 0.4], b: [0.3, -0.5]}}\n"
        "  - {joint: elbow, constant: 0.5}\n"
        f"plant:\n  links: {{{heavy}}}\n  joints: {{elbow: {{viscous: 0.2}}}}\n"))
    res = simulate_adaptive(k, sc, description=RRBOT, plant_dir=tmp_path / "plants")
    from ctcgen.commands.scenario import load_scenario

    scn = load_scenario(sc, desc)
    a = k.adaptive_settings(scn.settling_time)
    q_ref, qd_ref, qdd_ref = scn.reference(k.nq)
    Y = k.base_regressor_sl(q_ref[::20], qd_ref[::20], qd_ref[::20], qdd_ref[::20])
    folds = excitation(a, Y, k.mass_matrix(q_ref[::20])).e_folds(scn.horizon)
    err = estimate_errors(res)
    names = res.base_names
    excited = (folds >= 4) & (err[0] > 0.1)
    assert excited.sum() >= 2, dict(zip(names, folds))
    assert np.all(err[-1][excited] <= 0.25 * err[0][excited]), dict(zip(names, err[-1]))
    b = names.index("viscous_elbow")
    assert folds[b] == 0.0 and err[0][b] > 0.3
    assert err[-1][b] > 0.5 * err[0][b], (err[0][b], err[-1][b])


def test_gamma_along_the_reference(heavier) -> None:
    """``controller: {gamma: reference}``: Gamma's Jacobi scaling on the scenario's own
    reference makes every diagonal entry of Gamma W equal adaptation lam_mean (W = mean
    Y_b^T K_D^-1 Y_b along it); on the heavier plant's excitation trajectory the
    slowest rate of Gamma W rises (measured 0.45 -> 0.58 /s) and the estimates end closer
    (within 1e-2 and at most half the default's: measured 4.3e-3 against 1.2e-2)."""
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.control.adaptive import along_reference, excitation, information

    k, desc, adaptive, _, base = heavier
    sc = dataclasses.replace(load_scenario(base / "heavier.yaml", desc), gamma="reference")
    a = k.adaptive_settings(sc.settling_time)
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    Y = k.base_regressor_sl(q_ref[::40], qd_ref[::40], qd_ref[::40], qdd_ref[::40])
    M = k.mass_matrix(q_ref[::40])
    b = along_reference(a, Y, M)
    W = information(a.kd, M, Y)
    np.testing.assert_allclose(b.gamma * np.diag(W), 0.5 * np.mean(a.lam), rtol=1e-12)
    assert excitation(b, Y, M).eigenvalues.min() > 1.2 * excitation(a, Y, M).eigenvalues.min()
    res = simulate_adaptive(k, sc, description=DP, plant_dir=base / "plants")
    assert np.max(estimate_errors(res)[-1]) < 1e-2
    assert np.max(estimate_errors(res)[-1]) < 0.5 * np.max(estimate_errors(adaptive)[-1])
