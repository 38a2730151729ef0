"""ctcgen.core.blas: one BLAS thread for a block (what ``ctcgen excite`` runs under)."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.core import blas


def test_single_threaded_blas_sets_and_restores_the_thread_count() -> None:
    """Inside, every OpenBLAS library the process loaded runs one thread; after, the
    counts it had; the results are the same (to rounding: another blocking)."""
    libs = blas._loaded_openblas()
    if not libs:
        pytest.skip("no OpenBLAS library loaded (numpy built against another BLAS)")
    before = [get() for get, _ in libs]
    with blas.single_threaded_blas():
        assert [get() for get, _ in libs] == [1] * len(libs)
        W = np.random.default_rng(0).normal(size=(300, 40))
        inside = np.linalg.svd(W, compute_uv=False)
    assert [get() for get, _ in libs] == before
    np.testing.assert_allclose(inside, np.linalg.svd(W, compute_uv=False), rtol=1e-12)
    with pytest.raises(ZeroDivisionError), blas.single_threaded_blas():
        _ = 1 / 0  # an error inside restores them too
    assert [get() for get, _ in libs] == before
