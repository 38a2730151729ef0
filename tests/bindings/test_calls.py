"""ctcgen.bindings.calls: the Kernel's call paths, single states and batches (bit for
bit the same), the zero-copy single-state path and its fallbacks, and the arrays it
refuses."""
from __future__ import annotations

import numpy as np
import pytest


def test_single_and_batched_calls_agree(built) -> None:
    k = built("hand")
    s = np.random.default_rng(9).uniform(-1, 1, (7, k.nq))
    batch = k.mass_matrix(s)
    assert batch.shape == (7, k.nq, k.nq)
    for i in range(7):
        np.testing.assert_array_equal(k.mass_matrix(s[i]), batch[i])
    assert k.inverse_dynamics(s[0], s[1], s[2]).shape == (k.nq,)


def test_python_kernel_rejects_bad_arrays(built) -> None:
    k = built("double_pendulum")
    with pytest.raises(ValueError, match=r"shape \(2,\) or \(N, 2\)"):
        k.mass_matrix([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="mix of single states and batches"):
        k.inverse_dynamics(np.zeros(2), np.zeros((3, 2)), np.zeros(2))
    with pytest.raises(TypeError, match="numeric"):
        k.mass_matrix(["a", "b"])
    strided = np.zeros((4, 4))[:, ::2]  # non-contiguous: converted, not misread
    np.testing.assert_array_equal(k.mass_matrix(strided), k.mass_matrix(np.zeros((4, 2))))


def test_fast_single_state_path_falls_back_correctly(built) -> None:
    """Single states that the zero-copy path must not take (strided, other dtype,
    lists) give the same results; gains of another kernel are not mistaken for this
    one's cached struct."""
    k, other = built("arm3"), built("hand")
    rng = np.random.default_rng(3)
    x = [rng.uniform(-1, 1, 3) for _ in range(5)]
    g = k.default_gains()
    want = k.computed_torque(g, *x)
    strided = np.zeros((3, 2))
    strided[:, 0] = x[0]
    variants = [(strided[:, 0], *x[1:]), (x[0].astype(np.float32), *x[1:]),
                tuple(list(a) for a in x)]
    for args in variants:
        np.testing.assert_allclose(k.computed_torque(g, *args), want, rtol=1e-6)
    np.testing.assert_array_equal(k.computed_torque((g.kp, g.kv), *x), want)
    with pytest.raises(ValueError, match=r"kp and kv must have shape \(3,\)"):
        k.computed_torque(other.default_gains(), *x)
    np.testing.assert_array_equal(k.computed_torque(g, *x), want)
