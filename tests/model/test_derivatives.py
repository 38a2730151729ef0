"""The derivative kernels (inverse_dynamics_derivatives, forward_dynamics_derivatives,
computed_torque_derivatives) against central finite differences of our own kernels, and
their Python and C interfaces.

Pinocchio's computeRNEADerivatives and computeABADerivatives are the reference in
tests/e2e/test_pinocchio.py; ``ctcgen verify`` compares them with the complex-step
derivatives of the numpy reference and with AD of the SymPy model (tests/commands/test_verify.py).
Here, central differences have truncation error O(h^2 |f'''|) and roundoff
O(eps |f| / h). In q the step is 1e-5 (rad or m); the efforts are quadratic in qd and
linear in qdd and u (Coulomb friction is constant away from qd = 0, which the sampled
states avoid), where central differences are exact but for roundoff, so the step there
is 1e-3. 1e-7 relative is then well above both errors for these robots (the hand's
light fingers give large accelerations) and far below what a wrong row, column, sign
or term gives (O(1)).
"""
from __future__ import annotations

import numpy as np
import pytest

import ctcgen
from ctcgen.bindings.kernel import KernelError
from ctcgen.commands.verify import relative_error
from ctcgen.description import load_description

from helpers import ROOT, numbers_only_cflags

H = (1e-5, 1e-3, 1e-3)  # the step per argument: q, then qd, then qdd or u
RTOL_FD = 1e-7


def _states(k, n: int = 20, seed: int = 4) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    nq = k.nq
    qd = rng.uniform(0.2, 2.0, (n, nq)) * rng.choice([-1, 1], (n, nq))  # away from 0
    return (rng.uniform(-1.0, 1.0, (n, nq)) * 0.4, qd, rng.uniform(-5, 5, (n, nq)),
            rng.uniform(-5, 5, (n, nq)))


def _central(f, x: np.ndarray, *rest: np.ndarray, at: int = 0) -> np.ndarray:
    """d f / d (argument ``at``) by central differences: (N, m, n)."""
    args = [x, *rest]
    base = args[at]
    cols = []
    for j in range(base.shape[1]):
        e = np.zeros_like(base)
        e[:, j] = H[min(at, 2)]
        plus = [a + e if i == at else a for i, a in enumerate(args)]
        minus = [a - e if i == at else a for i, a in enumerate(args)]
        cols.append((f(*plus) - f(*minus)) / (2 * H[min(at, 2)]))
    return np.stack(cols, axis=2)


@pytest.mark.parametrize("name", ["pendulum", "arm3", "hand"])
def test_inverse_dynamics_derivatives_are_the_differences_of_inverse_dynamics(name, built):
    k = built(name)
    q, qd, qdd, _ = _states(k)
    du_dq, du_dqd = k.inverse_dynamics_derivatives(q, qd, qdd)
    assert du_dq.shape == du_dqd.shape == (len(q), k.nq, k.nq)
    assert relative_error(du_dq, _central(k.inverse_dynamics, q, qd, qdd, at=0)) <= RTOL_FD
    assert relative_error(du_dqd, _central(k.inverse_dynamics, q, qd, qdd, at=1)) <= RTOL_FD
    # du/dqdd is M: the header says so
    np.testing.assert_allclose(_central(k.inverse_dynamics, q, qd, qdd, at=2),
                               k.mass_matrix(q), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", ["pendulum", "arm3", "hand"])
def test_forward_dynamics_derivatives_are_the_differences_of_forward_dynamics(name, built):
    k = built(name)
    q, qd, _, u = _states(k)
    dq, dqd, M_inv = k.forward_dynamics_derivatives(q, qd, u)
    assert relative_error(dq, _central(k.forward_dynamics, q, qd, u, at=0)) <= RTOL_FD
    assert relative_error(dqd, _central(k.forward_dynamics, q, qd, u, at=1)) <= RTOL_FD
    assert relative_error(M_inv, _central(k.forward_dynamics, q, qd, u, at=2)) <= RTOL_FD
    eye = np.broadcast_to(np.eye(k.nq), M_inv.shape)
    np.testing.assert_allclose(M_inv @ k.mass_matrix(q), eye, atol=1e-10)


@pytest.mark.parametrize("name", ["pendulum", "arm3", "hand"])
def test_computed_torque_derivatives_are_the_differences_of_the_law(name, built):
    k = built(name)
    q, qd, qdd, _ = _states(k)
    g = k.default_gains()
    q_ref, qd_ref = q + 0.1, -qd

    def law(q_, qd_):
        return k.computed_torque(g, q_, qd_, q_ref, qd_ref, qdd)

    du_dq, du_dqd = k.computed_torque_derivatives(g, q, qd, q_ref, qd_ref, qdd)
    assert relative_error(du_dq, _central(law, q, qd, at=0)) <= RTOL_FD
    assert relative_error(du_dqd, _central(law, q, qd, at=1)) <= RTOL_FD
    # the formula of the header: the inverse dynamics' derivatives at v, minus M K
    v = qdd - g.kp * (q - q_ref) - g.kv * (qd - qd_ref)
    id_dq, id_dqd = k.inverse_dynamics_derivatives(q, qd, v)
    M = k.mass_matrix(q)
    np.testing.assert_allclose(du_dq, id_dq - M * g.kp, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(du_dqd, id_dqd - M * g.kv, rtol=1e-12, atol=1e-10)


def test_viscous_friction_is_on_the_diagonal_and_coulomb_adds_nothing(built):
    """arm3 has viscous and Coulomb friction: du/dqd at qd and at -qd differ by the
    velocity terms only (2 C's part is odd in qd), and at qd = 0 du/dqd = diag(viscous)
    exactly (C(q, 0) = 0; Coulomb's derivative is 0 there too)."""
    k = built("arm3")
    q, _, qdd, _ = _states(k)
    _, du_dqd = k.inverse_dynamics_derivatives(q, np.zeros_like(q), qdd)
    viscous = np.array([j["viscous"] for j in k.manifest["joints"]])
    assert np.any(viscous > 0)
    np.testing.assert_allclose(du_dqd, np.broadcast_to(np.diag(viscous), du_dqd.shape),
                               atol=1e-12)


def test_single_state_batch_and_bind_agree(built):
    k = built("arm3")
    q, qd, qdd, u = _states(k, n=5)
    batch = k.forward_dynamics_derivatives(q, qd, u)
    assert isinstance(batch, tuple) and len(batch) == 3
    one = k.forward_dynamics_derivatives(q[2], qd[2], u[2])
    for a, b in zip(one, batch):
        assert a.shape == (k.nq, k.nq)
        np.testing.assert_array_equal(a, b[2])
    listed = k.inverse_dynamics_derivatives(list(q[1]), list(qd[1]), list(qdd[1]))
    np.testing.assert_array_equal(listed[0], k.inverse_dynamics_derivatives(q, qd, qdd)[0][1])
    x = [np.ascontiguousarray(a[3]) for a in (q, qd, u)]
    bound = k.bind("forward_dynamics_derivatives", *x)
    out = bound()
    assert isinstance(out, tuple) and len(out) == 3
    for a, b in zip(out, batch):
        np.testing.assert_array_equal(a, b[3])
    mine = tuple(np.zeros((k.nq, k.nq)) for _ in range(2))
    bound = k.bind("inverse_dynamics_derivatives", *[np.ascontiguousarray(a) for a in
                                                     (q, qd, qdd)],
                   out=tuple(np.zeros((5, k.nq, k.nq)) for _ in range(2)))
    assert all(o.shape == (5, k.nq, k.nq) for o in bound())
    with pytest.raises(ValueError, match="2 outputs"):
        k.bind("inverse_dynamics_derivatives", *[np.ascontiguousarray(a[0]) for a in
                                                 (q, qd, qdd)], out=mine[0])
    with pytest.raises(ValueError, match="overlaps another output"):
        k.bind("inverse_dynamics_derivatives", *[np.ascontiguousarray(a[0]) for a in
                                                 (q, qd, qdd)], out=(mine[0], mine[0]))
    assert "tuple" in k.inverse_dynamics_derivatives.__doc__


def test_a_mass_matrix_that_is_not_positive_definite_gives_the_code_and_nan(built):
    """Builds refuse a singular M, so at run time it comes from bad input (a NaN
    angle): code 1 (NAME_ERR_SINGULAR), and every output NaN, not stale numbers."""
    k = built("arm3")
    bound = k.bind("forward_dynamics_derivatives", np.array([0.0, np.nan, 0.0]),
                   np.zeros(3), np.zeros(3))
    with pytest.raises(KernelError) as exc:
        bound()
    assert exc.value.code == 1
    assert all(np.isnan(o).all() for o in bound.out)


@pytest.mark.parametrize("name, route", [("double_pendulum", "aba"), ("arm3", "cholesky")])
def test_forward_dynamics_by_either_route_gives_the_code_and_nan(built, name, route):
    """forward_dynamics by the articulated-body algorithm (the double pendulum) or M's
    Cholesky factor (arm3), as the manifest records: a NaN angle makes a pivot NaN,
    hence code 1 (NAME_ERR_SINGULAR) and qdd NaN; at a sane state, qdd solves
    M qdd = u - h with the build's own M and h (rtol 1e-12)."""
    k = built(name)
    fd = next(f for f in k.manifest["functions"] if f["name"] == "forward_dynamics")
    assert fd["formulation"] == f"recursive ({route})"
    n = k.nq
    with pytest.raises(KernelError) as exc:
        k.forward_dynamics(np.full(n, np.nan), np.zeros(n), np.zeros(n))
    assert exc.value.code == 1
    q, qd, u = np.linspace(0.2, 0.9, n), np.linspace(-1, 1, n), np.linspace(1, 2, n)
    want = np.linalg.solve(k.mass_matrix(q), u - k.nonlinear_effects(q, qd))
    np.testing.assert_allclose(k.forward_dynamics(q, qd, u), want, rtol=1e-12)

def test_forward_dynamics_derivatives_of_two_subtrees(tmp_path):
    """The hand with its wrist fixed: the finger and the thumb hang from the base, two
    subtrees, so M is block diagonal and the solves run per block (the manifest's
    tree.blocks; the examples have one subtree each). Against numpy's LAPACK on the
    kernel's own M and du/dq at its qdd (rtol 1e-9), with the entries outside the blocks
    exactly 0, in double and in float (1e-4, as tests/codegen/test_kernels.py's float
    builds)."""
    text = (ROOT / "examples" / "hand.yaml").read_text().replace("name: hand", "name: hand2")
    src = tmp_path / "hand2.yaml"
    src.write_text(text.replace("type: revolute\n    parent: world",
                                "type: fixed\n    parent: world"))  # the wrist
    assert load_description(src).actuated[0].name == "finger_base"
    for precision, rtol in (("double", 1e-9), ("float", 1e-4)):
        with pytest.MonkeyPatch.context() as mp:
            mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags("hand2"))
            ctcgen.build(src, tmp_path / precision, precision=precision, force=True,
                         resources=False, functions=("forward_dynamics_derivatives",
                                                     "inverse_dynamics_derivatives",
                                                     "forward_dynamics", "mass_matrix"))
        k = ctcgen.load(tmp_path / precision)
        assert k.manifest["tree"]["blocks"] == [[0, 2], [0, 2], [2, 4], [2, 4]]
        q, qd, _, u = (a.astype(k.dtype) for a in _states(k))
        dq, dqd, M_inv = k.forward_dynamics_derivatives(q, qd, u)
        M = k.mass_matrix(q).astype(float)
        du_dq, du_dqd = k.inverse_dynamics_derivatives(q, qd, k.forward_dynamics(q, qd, u))
        assert relative_error(dq, -np.linalg.solve(M, du_dq.astype(float))) <= rtol
        assert relative_error(dqd, -np.linalg.solve(M, du_dqd.astype(float))) <= rtol
        assert relative_error(M_inv, np.linalg.inv(M)) <= rtol
        off = np.ones((4, 4), bool)
        off[:2, :2] = off[2:, 2:] = False
        assert all(np.all(a[:, off] == 0) for a in (dq, dqd, M_inv))
