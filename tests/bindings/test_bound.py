"""ctcgen.bindings.bound: Kernel.bind, a call bound to arrays that it reads in place
(the same results as the plain call, bit for bit), and what it refuses to bind."""
from __future__ import annotations

import numpy as np
import pytest


def test_bound_calls_read_their_arrays_in_place(built) -> None:
    k = built("arm3")
    rng = np.random.default_rng(4)
    x = [rng.uniform(-1, 1, 3) for _ in range(5)]
    g = k.default_gains()
    ct = k.bind("computed_torque", g, *x)
    np.testing.assert_array_equal(ct(), k.computed_torque(g, *x))
    out = ct.out
    x[0][:] = rng.uniform(-1, 1, 3)  # updated in place: the next call sees it
    assert ct() is out
    np.testing.assert_array_equal(out, k.computed_torque(g, *x))
    Q = rng.uniform(-1, 1, (6, 3))
    M = np.empty((6, 3, 3))
    mm = k.bind("mass_matrix", Q, out=M)
    assert mm() is M
    np.testing.assert_array_equal(M, k.mass_matrix(Q))
    B = [rng.uniform(-1, 1, (6, 3)) for _ in range(5)]
    np.testing.assert_array_equal(k.bind("computed_torque", g, *B)(),
                                  k.computed_torque(g, *B))


def test_bind_rejects_what_it_cannot_use_in_place(built) -> None:
    k = built("arm3")
    z = np.zeros(3)
    with pytest.raises(ValueError, match="not a kernel function"):
        k.bind("simulate", z)
    with pytest.raises(TypeError, match=r"takes 3 arguments \(q, qd, qdd\), got 2"):
        k.bind("inverse_dynamics", z, z)
    with pytest.raises(TypeError, match="C-contiguous numpy array of dtype float64"):
        k.bind("mass_matrix", [0.0, 0.0, 0.0])
    with pytest.raises(TypeError, match="C-contiguous"):
        k.bind("mass_matrix", np.zeros((3, 2))[:, 0])
    with pytest.raises(TypeError, match="dtype float64"):
        k.bind("mass_matrix", np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(N, 3\)"):
        k.bind("mass_matrix", np.zeros(4))
    with pytest.raises(ValueError, match="all inputs"):
        k.bind("coriolis_matrix", z, np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        k.bind("mass_matrix", z, out=np.zeros(3))
    read_only = np.zeros(3)
    read_only.setflags(write=False)
    with pytest.raises(ValueError, match="writable"):
        k.bind("gravity_vector", z, out=read_only)
    buf = np.zeros(6)
    with pytest.raises(ValueError, match="out overlaps q"):
        k.bind("gravity_vector", buf[:3], out=buf[1:4])
