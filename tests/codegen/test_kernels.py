"""Compiled C kernels against the SymPy reference, the numeric Newton-Euler
reference and the physics identities (rtol 1e-9 in double)."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.bindings.kernel import KernelError
from ctcgen.commands.verify import Reference, relative_error, sample_states, verify
from ctcgen.core.errors import UsageError
from ctcgen.model.reference import rnea

from helpers import EXAMPLES, RTOL, numbers_only_cflags, recompiled


@pytest.mark.parametrize("name", EXAMPLES)
def test_verify_against_sympy(built, models, name: str) -> None:
    report = verify(built(name), models(name), n=1000)
    assert report.tolerance == 1e-10
    assert report.ok, "\n".join(report.lines())
    assert set(report.errors) >= {"mass_matrix", "coriolis_matrix", "gravity_vector",
                                  "friction_force", "nonlinear_effects", "inverse_dynamics",
                                  "forward_dynamics", "computed_torque"}


@pytest.mark.parametrize("name", ["pendulum", "arm3", "hand"])
def test_verify_float_build(built, models, name: str) -> None:
    """Float builds verify within 1e-4: two chains and a tree (the hand: the only float
    build of a tree the suite verifies); they leave composite_update out, and say so."""
    k = built(name, "float")
    assert k.dtype == np.float32
    report = verify(k, models(name), n=300)
    assert report.tolerance == 1e-4
    assert report.ok, "\n".join(report.lines())
    # the composite update is not in a float build (docs/control.md): said, not compared
    assert "composite_update" not in report.errors
    assert report.left_out == {"composite_update": "not in a float build"}
    assert f"{name}_composite_update is not in a float build" in " ".join(
        (k.out_dir / f"{name}.h").read_text().replace(" * ", " ").split())
    with pytest.raises(AttributeError, match="roundoff bound exceeds the estimates"):
        k.composite_update(*[None] * 14)


def test_verify_refuses_a_kernel_of_other_joints(built, models) -> None:
    """The arm's kernel is not the hand's model: refused with the fix, not compared."""
    with pytest.raises(UsageError, match=r"the kernel has 3 joint\(s\) \(yaw, shoulder, "
                                         r"extend\) but .*hand.yaml has 5 .*rebuild it"):
        verify(built("arm3"), models("hand"), n=10)


@pytest.mark.parametrize("name", EXAMPLES)
def test_inverse_dynamics_matches_newton_euler(built, models, name: str) -> None:
    k, dyn = built(name), models(name)
    s = sample_states(dyn, 200, seed=3)
    got = k.inverse_dynamics(s["q"], s["qd"], s["qdd"])
    want = np.array([rnea(dyn.desc, q, qd, qdd) for q, qd, qdd in zip(s["q"], s["qd"], s["qdd"])])
    assert relative_error(got, want) <= RTOL


@pytest.mark.parametrize("name", EXAMPLES)
def test_mass_matrix_columns_from_inverse_dynamics(built, models, name: str) -> None:
    """M e_i = ID(q, 0, e_i) - ID(q, 0, 0); C qd - u_f = ID(q, qd, 0) - ID(q, 0, 0)."""
    k, dyn = built(name), models(name)
    s = sample_states(dyn, 50, seed=4)
    zero = np.zeros_like(s["q"])
    base = k.inverse_dynamics(s["q"], zero, zero)
    M = k.mass_matrix(s["q"])
    for i in range(dyn.nq):
        e = np.zeros_like(s["q"])
        e[:, i] = 1.0
        col = k.inverse_dynamics(s["q"], zero, e) - base
        assert relative_error(col, M[:, :, i]) <= RTOL
    cqd = np.einsum("nij,nj->ni", k.coriolis_matrix(s["q"], s["qd"]), s["qd"])
    diff = k.inverse_dynamics(s["q"], s["qd"], zero) - base
    assert relative_error(diff, cqd - k.friction_force(s["qd"])) <= RTOL
    np.testing.assert_allclose(base, k.gravity_vector(s["q"]), rtol=RTOL, atol=1e-12)


@pytest.mark.parametrize("name", EXAMPLES)
def test_forward_inverts_inverse_dynamics(built, models, name: str) -> None:
    k, dyn = built(name), models(name)
    s = sample_states(dyn, 200, seed=5)
    u = k.inverse_dynamics(s["q"], s["qd"], s["qdd"])
    assert relative_error(k.forward_dynamics(s["q"], s["qd"], u), s["qdd"]) <= 1e-8


@pytest.mark.parametrize("name", EXAMPLES)
def test_mass_matrix_is_symmetric_and_skew_identity(built, models, name: str) -> None:
    """M = M^T exactly; x^T (Mdot - 2C) x = 0 with Mdot by central differences."""
    k, dyn = built(name), models(name)
    s = sample_states(dyn, 50, seed=6)
    M = k.mass_matrix(s["q"])
    assert np.array_equal(M, np.swapaxes(M, 1, 2))
    h = 1e-5
    Mdot = (k.mass_matrix(s["q"] + h * s["qd"]) - k.mass_matrix(s["q"] - h * s["qd"])) / (2 * h)
    N = Mdot - 2 * k.coriolis_matrix(s["q"], s["qd"])
    x = np.random.default_rng(0).normal(size=s["q"].shape)
    quad = np.einsum("ni,nij,nj->n", x, N, x)
    # Scale: the terms' own size, plus the central-difference noise floor of M.
    C = k.coriolis_matrix(s["q"], s["qd"])
    scale = (np.einsum("ni,nij,nj->n", np.abs(x), np.abs(Mdot) + 2 * np.abs(C), np.abs(x))
             + 1e-4 * np.max(np.abs(M)) * np.einsum("ni,ni->n", x, x))
    assert np.max(np.abs(quad) / scale) < 1e-6


@pytest.mark.parametrize("name", EXAMPLES)
def test_energy_conserved_in_free_frictionless_motion(built, models, name: str) -> None:
    """u = -u_f cancels friction; RK4 at 1 ms for 1 s keeps E = T + V to 1e-7 relative."""
    k, dyn = built(name), models(name)
    ref = Reference(dyn)
    s = sample_states(dyn, 1, seed=7)
    q, qd = s["q"][0].copy(), s["qd"][0] * 0.5

    def f(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return qd, k.forward_dynamics(q, qd, -k.friction_force(qd))

    def energy(q: np.ndarray, qd: np.ndarray) -> float:
        return 0.5 * qd @ k.mass_matrix(q) @ qd + ref.potential_energy(q[None])[0]

    dt, e0 = 1e-3, energy(q, qd)
    kinetic0 = 0.5 * qd @ k.mass_matrix(q) @ qd
    for _ in range(1000):
        k1 = f(q, qd)
        k2 = f(q + dt / 2 * k1[0], qd + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], qd + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], qd + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    scale = max(abs(e0), kinetic0, 1e-9)
    assert abs(energy(q, qd) - e0) / scale < 1e-7


def _hand_built_with(built, define: str, out, monkeypatch, numbers_only: bool = False):
    """The session's hand build (conftest's ``built``: the default flags) with its
    extension compiled again into ``out`` with the default flags plus -D``define``, or
    with ``numbers_only``, helpers.numbers_only_cflags plus -D``define`` (-O0, one copy of
    the expression code, the large functions at -O0 too: the same IEEE operations in the
    same order, a fifth of the compile); helpers.recompiled: the same sources, not
    derived again."""
    from ctcgen.bindings.build import DEFAULT_CFLAGS

    flags = numbers_only_cflags("hand").split() if numbers_only else list(DEFAULT_CFLAGS)
    monkeypatch.setenv("CTCGEN_CFLAGS", " ".join([*flags, f"-D{define}"]))
    return recompiled(built("hand"), out)


def _every_function(k, seed: int) -> list[tuple[str, tuple]]:
    """(method, arguments) for each kernel function, on 200 random states."""
    rng = np.random.default_rng(seed)
    q, qd, qdd = (rng.uniform(-4, 4, (200, k.nq)) for _ in range(3))
    return [("mass_matrix", (q,)), ("coriolis_matrix", (q, qd)), ("gravity_vector", (q,)),
            ("inverse_dynamics", (q, qd, qdd)), ("nonlinear_effects", (q, qd)),
            ("forward_dynamics", (q, qd, qdd)),
            ("computed_torque", (k.default_gains(), q, qd, qdd, qd, qdd))]


def test_own_and_libm_trig_paths_agree(built, tmp_path, monkeypatch) -> None:
    """The kernels read cos q and sin q from one up-front evaluation: NAME.c's own
    NAME_sincos by default, libm's cos and sin with NAME_LIBM_TRIG. Both are within an ulp
    of the exact values, so the kernels agree to a few ulp. (libm's build at
    numbers_only_cflags: the same numbers as at the default flags.)"""
    k = built("hand")
    scalar = _hand_built_with(built, "HAND_LIBM_TRIG", tmp_path / "scalar", monkeypatch,
                              numbers_only=True)
    for f, args in _every_function(k, seed=5):
        got, want = getattr(scalar, f)(*args), getattr(k, f)(*args)
        assert relative_error(got, want) <= 1e-13, f


def test_target_clones_agree_bitwise(built, tmp_path, monkeypatch) -> None:
    """With gcc on x86-64 glibc the expression code and NAME_sincos also have AVX-512 and
    AVX clones, one picked at load time (target_clones). They are the same IEEE operations
    in the same
    order, with no FMA contraction, so whichever this processor runs must agree with the
    baseline build bit for bit, with and without the AVX-512 clone. The baseline is one
    copy of the expression code at -O0 (helpers.numbers_only_cflags, which the tests'
    numbers-only builds use): the default -O2 build and its clones give its numbers bit
    for bit, which is what those builds rely on."""
    k = built("hand")
    baseline = _hand_built_with(built, "HAND_NO_TARGET_CLONES", tmp_path / "baseline",
                                monkeypatch, numbers_only=True)
    avx = _hand_built_with(built, "HAND_NO_AVX512", tmp_path / "avx", monkeypatch)
    for f, args in _every_function(k, seed=6):
        want = getattr(baseline, f)(*args)
        for kernel in (k, avx):
            np.testing.assert_array_equal(getattr(kernel, f)(*args), want, f)


def test_forward_dynamics_with_nan_state(built) -> None:
    """A NaN that reaches M is reported by the Cholesky's status code; one that does
    not (the pendulum's M is constant) propagates to qdd."""
    k = built("double_pendulum")
    with pytest.raises(KernelError, match="not positive definite"):
        k.forward_dynamics([np.nan, np.nan], [0.0, 0.0], [0.0, 0.0])
    assert np.all(np.isnan(k.mass_matrix([np.nan, np.nan])[:, 0]))
    p = built("pendulum")
    assert np.isnan(p.forward_dynamics([np.nan], [0.0], [0.0])[0])
    assert p.mass_matrix([np.nan])[0, 0] == pytest.approx(1 / 3)
