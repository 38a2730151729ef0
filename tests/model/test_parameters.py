"""ctcgen.model.parameters: the base map (which columns of the regressor are kept, the
exact combinations the dropped ones fold into, an unclear rank refused) and to_base."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.model.parameters import base_map


def test_base_map_is_exact_and_rejects_an_unclear_rank() -> None:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(200, 3))
    Y = np.column_stack([A, A[:, 0] - 2 * A[:, 2], np.zeros(200), 0.5 * A[:, 1]])
    b = base_map(Y, ("a", "b", "c", "d", "e", "f"), states=200, seed=0)
    assert b.columns == (0, 1, 2) and b.unidentifiable == ("e",)
    assert b.lines() == ["b0 = a + d", "b1 = b + 0.5 f", "b2 = c - 2 d"]
    pi = rng.normal(size=6)
    np.testing.assert_allclose(Y[:, :3] @ b.to_base(pi), Y @ pi, rtol=1e-12)
    with pytest.raises(ValueError, match="pi must have 6 entries"):
        b.to_base(np.zeros(5))
    # a column independent by a relative 1e-7: kept by the residual test (1e-8), within
    # the SVD's threshold (1e-8 sqrt(rows)): the two disagree, and that is an error
    with pytest.raises(ValueError, match="ill-conditioned"):
        base_map(np.column_stack([A, A[:, 0] + 1e-7 * A[:, 1] * A[:, 2]]), tuple("abcd"),
                 states=200, seed=0, tolerance=1e-8)


def test_base_map_is_least_squares_and_to_base_takes_a_batch() -> None:
    """K comes from the Gram-Schmidt's R by back substitution (no BLAS, the same bits on
    every CPU): the exact combinations, and lstsq's K, at 1e-12, with columns of other
    scales and a dependent column that needs a kept column after a dropped one; to_base
    of (N, np) is matrix @ pi per row."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(300, 5)) * [1.0, 10.0, 0.1, 3.0, 1e-3]
    Y = np.column_stack([A[:, 0], A[:, 1], 0.3 * A[:, 0] - 2 * A[:, 1], A[:, 2], A[:, 3],
                         0.7 * A[:, 3] + 0.01 * A[:, 2] - A[:, 0], A[:, 4]])
    b = base_map(Y, tuple("abcdefg"), states=300, seed=0)
    assert b.columns == (0, 1, 3, 4, 6)
    exact = np.array([[0.3, -1.0], [-2.0, 0.0], [0.0, 0.01], [0.0, 0.7], [0.0, 0.0]])
    np.testing.assert_allclose(b.matrix[:, [2, 5]], exact, rtol=1e-12, atol=1e-14)
    K = np.linalg.lstsq(Y[:, list(b.columns)], Y[:, [2, 5]], rcond=None)[0]
    np.testing.assert_allclose(b.matrix[:, [2, 5]], np.where(exact == 0, 0.0, K),
                               rtol=1e-12, atol=0)
    pis = rng.normal(size=(4, 7))
    np.testing.assert_allclose(b.to_base(pis), pis @ b.matrix.T, rtol=1e-14)
    np.testing.assert_allclose(b.to_base(pis[1]), b.matrix @ pis[1], rtol=1e-14)
