"""The composite adaptive law with the least-squares gain (ctcgen.control.composite).

Tolerances: the filtered-regressor identity F[tau] = W_f pi at 1e-9 relative along a
DOP853 trajectory (rtol 1e-12); Y_p and Y_r against M, C, G, u_f at RTOL; the sampled
loop against the C loop of the gradient law at 1e-9; the figures of the closed loop as
stated in each test (measured values in docs/control.md)."""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ctcgen
from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.simulate import simulate_adaptive
from ctcgen.control import composite as comp
from ctcgen.control.adaptive import Adaptive

from helpers import ROOT, RTOL, numbers_only_cflags, robot_data

DP = ROOT / "examples" / "double_pendulum.yaml"


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """The builds made here (the scenarios' plants, the URDF arm) compile at -O0
    (numbers_only_cflags: the same IEEE results as the default flags, which conftest's
    ``built`` kernels keep): these tests check numbers and convergence, not speed."""
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("double_pendulum_plant"))


def test_momentum_and_remainder_regressors(built) -> None:
    """Y_p pi = M qd and Y_r pi = G - u_f - C^T qd on the base parameters, at random states."""
    k = built("double_pendulum")
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-2, 2, (20, k.nq)), rng.uniform(-2, 2, (20, k.nq))
    pi = k.base_parameters.to_base(k.default_params)
    Yp, Yr = comp.pieces(k.base_regressor_sl, q, qd)
    want_p = np.einsum("nij,nj->ni", k.mass_matrix(q), qd)
    want_r = (k.gravity_vector(q) - k.friction_force(qd)
              - np.einsum("nji,nj->ni", k.coriolis_matrix(q, qd), qd))
    for Y, want in ((Yp, want_p), (Yr, want_r)):
        np.testing.assert_allclose(np.einsum("nib,b->ni", Y, pi), want, rtol=RTOL,
                                   atol=RTOL * np.max(np.abs(want)))


def test_filtered_regressor_identity_along_a_trajectory(built) -> None:
    """F[tau] = W_f pi_b with W_f = lam_f (Y_p - F[Y_p]) + F[Y_r], no acceleration used:
    the plant (the double pendulum's kernel) and the three filters integrated together
    by DOP853 (rtol 1e-12) for 2 s under a tracking torque whose velocities stay > 0 (no
    Coulomb switching); 1e-9 relative at 21 samples (measured 4.7e-14)."""
    k = built("double_pendulum")
    nq = k.nq
    pi = k.base_parameters.to_base(k.default_params)
    nb, lf = pi.size, 7.0
    w = np.array([1.0, 0.8])

    def torque(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        qr = w * t + 0.2 * np.sin([3 * t, 2 * t])
        qdr = w + np.array([0.6 * np.cos(3 * t), 0.4 * np.cos(2 * t)])
        qddr = np.array([-1.8 * np.sin(3 * t), -0.8 * np.sin(2 * t)])
        return k.inverse_dynamics(q, qd, qddr + 25 * (qr - q) + 10 * (qdr - qd))

    def parts(x: np.ndarray) -> tuple[np.ndarray, ...]:
        q, qd = x[:nq], x[nq:2 * nq]
        Fp = x[2 * nq:2 * nq + nq * nb].reshape(nq, nb)
        Fr = x[2 * nq + nq * nb:2 * nq + 2 * nq * nb].reshape(nq, nb)
        return q, qd, Fp, Fr, x[-nq:]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, qd, Fp, Fr, Fu = parts(x)
        u = torque(t, q, qd)
        Yp, Yr = comp.pieces(k.base_regressor_sl, q, qd)
        return np.concatenate([qd, k.forward_dynamics(q, qd, u), (lf * (Yp[0] - Fp)).ravel(),
                               (lf * (Yr[0] - Fr)).ravel(), lf * (u - Fu)])

    q0, qd0 = np.zeros(nq), np.array([1.6, 1.2])
    Yp0, _ = comp.pieces(k.base_regressor_sl, q0, qd0)
    x0 = np.concatenate([q0, qd0, Yp0[0].ravel(), np.zeros(nq * nb), np.zeros(nq)])
    sol = solve_ivp(rhs, (0, 2), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0, 2, 21))
    assert sol.success and np.all(sol.y[nq:2 * nq] > 0)
    worst = 0.0
    for j in range(1, sol.y.shape[1]):
        q, qd, Fp, Fr, Fu = parts(sol.y[:, j])
        Yp, _ = comp.pieces(k.base_regressor_sl, q, qd)
        W = lf * (Yp[0] - Fp) + Fr
        worst = max(worst, float(np.max(np.abs(W @ pi - Fu)) / np.max(np.abs(Fu))))
    assert worst < 1e-9


def _synthetic(nb: int = 8, nq: int = 2) -> Adaptive:
    return Adaptive(np.full(nq, 5.0), np.full(nq, 2.0), np.geomspace(1e-3, 10, nb),
                    np.full(nb, -np.inf), np.full(nb, np.inf))


@pytest.mark.parametrize("forgetting", [0.0, 2.0])
def test_gain_stays_bounded_and_positive_definite(forgetting: float) -> None:
    """The sampled update keeps P symmetric positive definite and max_b P_bb / gamma_b
    <= max(c0, k0), under data that excite only some directions (W_f of rank 2 of 8,
    large rows, T = 1 ms, 5000 updates): with forgetting the unexcited directions grow
    back to the bound and no further, without it P only shrinks."""
    a = _synthetic()
    rng = np.random.default_rng(0)
    basis = rng.normal(size=(2, 8))
    c = comp.Composite(a, filter=5.0, weight=3.0, gain=10.0, forgetting=forgetting, bound=20.0)
    x = comp.State(np.zeros(8), np.diag(c.gain * a.gamma), np.zeros((2, 8)), np.zeros((2, 8)),
                   np.zeros(2))
    rho = []
    for _ in range(5000):
        Y = rng.normal(size=(2, 2)) @ basis * 30
        x, _ = comp.update(c, x, Y, Y, Y, rng.normal(size=2) * 0.1, rng.normal(size=2), 1e-3,
                           np.diag([2.0, 0.5]))
        ev = np.linalg.eigvalsh(x.P)
        assert np.all(ev > 0) and np.array_equal(x.P, x.P.T)
        rho.append(comp.gain_ratio(c, x.P))
    assert max(rho) <= 20.0 * (1 + 1e-12)
    if forgetting:
        assert rho[-1] > 19.0       # grown back to the bound in the unexcited directions
    else:
        assert np.all(np.diff(rho) <= 1e-12 * 20)   # only shrinks


def test_settings_are_checked() -> None:
    a = _synthetic()
    for kw in ({"filter": 0.0}, {"filter": 1.0, "gain": -1.0},
               {"filter": 1.0, "forgetting": np.nan}, {"filter": 1.0, "bound": 0.0}):
        with pytest.raises(ValueError, match="composite"):
            comp.Composite(a, **kw)


@pytest.fixture(scope="module")
def heavier(built, tmp_path_factory):
    """The double pendulum on a multisine reference, both links 1.3 x heavier, RK4 at
    0.5 ms, control every 2 steps (1 kHz ZOH)."""
    import sys
    sys.path.insert(0, str(ROOT / "bench"))
    from adaptive import multisine_text

    k = built("double_pendulum")
    desc = ctcgen.load_description(DP)
    base = tmp_path_factory.mktemp("composite")
    text = multisine_text(desc)
    text = re.sub(r"(?m)^dt: .*$", "dt: 0.0005", text)
    text = re.sub(r"(?m)^control_rate: .*$", "control_rate: 1000", text)
    text += "plant:\n  links: {upper: {mass_scale: 1.3}, lower: {mass_scale: 1.3}}\n"
    path = base / "heavier.yaml"
    path.write_text(text, encoding="utf-8")
    return k, desc, load_scenario(path, desc), base


def test_without_prediction_it_is_the_gradient_law(heavier) -> None:
    """weight 0, P = Gamma: the sampled loop of ctcgen.control.composite is the C loop of
    the gradient law with the zero-order hold (NAME_simulate_adaptive, control_every 2),
    step for step, to 1e-9 (0.5 s)."""
    from ctcgen.commands.simulate import _plant
    from ctcgen.core.progress import Progress

    k, desc, sc, base = heavier
    sc = dataclasses.replace(sc, horizon=0.5)
    a = k.adaptive_settings(sc.settling_time)
    grad = simulate_adaptive(k, sc, description=desc, adaptive=a, plant_dir=base / "plants")
    _, simulated, _, sc = _plant(k, desc, sc, base / "plants", Progress(quiet=True))
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    run = comp.simulate(comp.composite(a, weight=0.0, gain=1.0), k.base_regressor_sl,
                        k.mass_matrix, simulated.forward_dynamics, np.array(sc.q0, float),
                        np.array(sc.qd0, float), grad.pi_hat[0], q_ref, qd_ref, qdd_ref,
                        sc.dt, sc.control_every)
    np.testing.assert_allclose(run.q, grad.q, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(run.pi_hat, grad.pi_hat, rtol=1e-9,
                               atol=1e-9 * np.max(np.abs(grad.pi_hat)))


def test_sampled_prediction_error_is_the_sampling_floor(heavier) -> None:
    """Plant = model, pi_hat exact and held (P ~ 0): the sampled filters' prediction
    error |e_p| / |F[u]| is the sampling's alone. Its median over the second half stays
    below 2e-4 at T = 1 ms and 2 ms (measured 5.5e-5 at 1 ms; with the rectangle rule
    on Y_r instead of the trapezoid it was 4.7e-4; a wrong Y_p or Y_r gives > 1e-2)."""
    k, _, sc, _ = heavier
    a = k.adaptive_settings(sc.settling_time)
    pi = k.base_parameters.to_base(k.default_params)
    s2 = dataclasses.replace(sc, horizon=3.0)
    q_ref, qd_ref, qdd_ref = s2.reference(k.nq)
    for every in (4, 2):
        run = comp.simulate(comp.composite(a, gain=1e-12), k.base_regressor_sl,
                            k.mass_matrix, k.forward_dynamics, np.array(sc.q0, float),
                            np.array(sc.qd0, float), pi, q_ref, qd_ref, qdd_ref, sc.dt, every)
        med = float(np.nanmedian(run.prediction[len(run.t) // 2:]))
        assert med < 2e-4, (every, med)


@pytest.mark.slow
def test_composite_identifies_a_two_joint_urdf(tmp_path) -> None:
    """A real URDF the tests did not name before (example-robot-data's asr_twodof
    TwoDofs.urdf, 2 joints, 9 base parameters): links x1.2 / x0.8, bench/adaptive.py's
    multisine reference, RK4 at 0.5 ms, 1 kHz ZOH for both laws, 6 s. The composite law
    (defaults): every parameter whose information c0 kappa r_b T (bench/adaptive.py's
    ``information``, W_f's excitation) is >= 100 ends within 1 % of its scale, the median
    error ends at most a third of the gradient law's and the RMS tracking error over
    the last quarter at least 10x below it (measured in docs/control.md)."""
    import sys
    sys.path.insert(0, str(ROOT / "bench"))
    from adaptive import arm_scenario, information

    from ctcgen.commands.simulate import _plant
    from ctcgen.commands.simulation.summary import estimate_errors, estimate_scale
    from ctcgen.core.progress import Progress

    urdf = robot_data("asr_twodof_description/urdf/TwoDofs.urdf")
    k, desc, sc, _ = arm_scenario(urdf, tmp_path, 0.0005, 6.0, 2)
    a = k.adaptive_settings(sc.settling_time)
    grad = simulate_adaptive(k, sc, description=desc, adaptive=a, plant_dir=tmp_path / "p")
    _, simulated, _, sc = _plant(k, desc, sc, tmp_path / "p", Progress(quiet=True))
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    c = comp.composite(a)
    run = comp.simulate(c, k.base_regressor_sl, k.mass_matrix, simulated.forward_dynamics,
                        np.array(sc.q0, float), np.array(sc.qd0, float), grad.pi_hat[0],
                        q_ref, qd_ref, qdd_ref, sc.dt, sc.control_every)
    err_c = np.abs(run.pi_hat[-1] - grad.pi_plant) / estimate_scale(grad.pi_plant,
                                                                     grad.sensitivity)
    err_g = estimate_errors(grad)[-1]
    _, info = information(k, c, run, sc.dt, sc.horizon)
    n = len(run.t)

    def rms(q: np.ndarray) -> float:
        return float(np.sqrt(np.mean((q - q_ref)[3 * n // 4:] ** 2)))

    assert np.sum(info >= 100) >= 2 and np.all(err_c[info >= 100] <= 0.01), (info, err_c)
    assert np.median(err_c) * 3 <= np.median(err_g), (err_c, err_g)
    assert rms(run.q) * 10 <= rms(grad.q), (rms(run.q), rms(grad.q))


def test_c_update_follows_the_numpy_update_over_a_run(built) -> None:
    """NAME_composite_update (the C estimator step) chained over 300 updates from
    :func:`comp.start` (the first with started = 0, given NaN for the F[Y_p] and Y_r it
    must not read) along a moving state, against
    :func:`comp.reference_update` (numpy) on the kernel's regressor and M (which verify
    compares with the Newton-Euler reference's; verify's composite_update row compares
    the whole step with it at 1000 states), each fed its own previous state: pi_hat, P,
    the filters and e_p agree at 1e-9 relative to each one's scale at every update (the
    box and the forgetting active)."""
    from types import SimpleNamespace

    from ctcgen.bindings.kernel import KernelError

    k = built("double_pendulum")
    ref = SimpleNamespace(base_regressor_sl=k.base_regressor_sl, mass_matrix=k.mass_matrix)
    a = k.default_adaptive()
    law = comp.composite(a, forgetting=2.0, bound=1.5)
    T = 1e-3
    pi0 = k.base_parameters.to_base(k.default_params) * np.linspace(0.6, 1.4, k.sizes["nb"])
    t = np.arange(300) * T
    w = np.array([[3.0, 5.0]])
    q, qd = np.sin(w * t[:, None]), w * np.cos(w * t[:, None])
    q_ref, qd_ref, qdd_ref = 0.9 * q + 0.1, 0.9 * qd, -0.9 * w ** 2 * q
    Yp0 = comp.pieces(k.base_regressor_sl, q[:1], qd[:1])[0][0]
    x0 = comp.start(law, pi0, Yp0)
    state_n = [x0.pi_hat, x0.P, x0.Fp, x0.Fr, x0.Fu, np.zeros_like(x0.Fr)]
    # not started, the C update takes F[Y_p] = Y_p itself: its Fp and Yr are not read
    state_c = [x0.pi_hat, x0.P, np.full_like(x0.Fp, np.nan), x0.Fr, x0.Fu,
               np.full_like(x0.Fr, np.nan)]
    faces = 0
    for i in range(t.size):
        c = comp.constants(law, T, i > 0)
        u = k.adaptive_torque(a, q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i], state_n[0])[0]
        args = (q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i], u)
        got = k.composite_update(a, c, *args, *state_c)
        want = comp.reference_update(ref, a, c, *(x[None] for x in (*args, *state_n)))
        for g, w_ in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w_[0], rtol=0, atol=1e-9 * np.max(np.abs(w_)))
        state_c, state_n = list(got[:6]), [w_[0] for w_ in want[:6]]
        faces += int(np.any(state_n[0] == np.asarray(a.lower)))
    assert faces > 0  # the projection ran
    assert np.linalg.eigvalsh(state_c[1])[0] > 0
    with pytest.raises(KernelError):
        k.composite_update(a, comp.constants(law, T, True) * [1, 1, 1, 1, 0, 1], *args,
                           *state_c)


@pytest.mark.parametrize("name", ["pendulum", "arm3", "hand"])
def test_verify_row_holds_to_the_roundoff_bound(built, name) -> None:
    """ctcgen verify's composite_update row (the C step against comp.update on the
    numpy Newton-Euler reference's regressor and M) passes in double, each output held
    per state to its first-order roundoff bound (comp.roundoff_bounds; between 1e-10
    and 1e-8): a chain, a 3-joint arm and the hand (a tree, where the fixed 1e-10 failed:
    4.3e-10). The bound is not vacuous: the cap keeps it at most 1e-8."""
    from ctcgen.commands.verify import verify

    k = built(name)
    desc = ctcgen.load_description(ROOT / "examples" / f"{name}.yaml")
    report = verify(k, desc, n=20, policy="numeric")
    assert report.passed("composite_update"), report.lines()
    assert 1e-10 <= report.bounded["composite_update"] <= 1e-8
    assert "composite_update+" in "\n".join(report.lines())


class _Perturbed:
    """A kernel whose composite_update output ``which`` is off by ``rel`` times its
    largest entry (a deliberately wrong kernel); everything else is the kernel's."""

    def __init__(self, kernel, which: int, rel: float):
        self._k, self._which, self._rel = kernel, which, rel

    def __getattr__(self, name):
        return getattr(self._k, name)

    def composite_update(self, *args):
        out = list(self._k.composite_update(*args))
        x = out[self._which]
        out[self._which] = x + self._rel * np.max(np.abs(x))
        return tuple(out)


@pytest.mark.parametrize("which, rel", [(0, 1e-7), (1, 1e-9), (6, 1e-9), (2, 1e-9)])
def test_a_wrong_update_fails_the_verify_row(built, which, rel) -> None:
    """The row's tolerance can fail: pi_hat off by 1e-7 of its scale (above the 1e-8
    cap), P, e_p or F[Y_p] off by 1e-9 (above the fixed 1e-10 their bounds stay at on
    arm3) are reported FAIL."""
    from ctcgen.commands.verify import verify

    k = built("arm3")
    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    report = verify(_Perturbed(k, which, rel), desc, n=20, policy="numeric")
    assert not report.passed("composite_update"), report.lines()
    assert report.passed("adaptive_torque")
    line = next(x for x in report.lines() if x.startswith("composite_update"))
    assert line.rstrip().endswith("FAIL"), line
