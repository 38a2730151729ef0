"""``ctcgen identify`` on long logs: the base regressor is accumulated in chunks, per
joint into the R factor of [Y_j, u_j] (a QR update per chunk), so memory does not grow
with nq nb per sample. Checked against the direct solution (numpy's lstsq on the whole
stacked regressor, weighted as docs/identification.md says), chunked against unchunked
(a filtered log: each chunk low-passed with a margin), and by the peak of numpy's
allocations (tracemalloc). bench/identify_log.py measures a long log's time and memory."""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands import identify as ident

from helpers import ROOT, arm3_log, require

require("scipy")
# these logs are noisy and short: the fits' warnings (not physical, hardly determined)
# are expected; test_logs.py checks the warnings
pytestmark = pytest.mark.filterwarnings("ignore::ctcgen.commands.identify.IdentificationWarning")


def test_accumulated_factors_give_the_direct_weighted_least_squares(tmp_path: Path) -> None:
    """The fit from the per-joint R factors equals weighted least squares on the whole
    stacked regressor (numpy's lstsq, OLS then rows weighted by 1 / sigma_j), and so do
    the residual RMS per joint and sigma_j; rtol 1e-9."""
    from ctcgen.commands.logs import estimate, read_log
    from ctcgen.model.recursive import RecursiveFormulation

    path = tmp_path / "log.csv"
    arm3_log(path, 3000, derivatives=True)
    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    r = ctcgen.identify(desc, [path], consistent=False)
    smp = estimate(read_log(path, desc))
    form = RecursiveFormulation.of(desc)
    Y = ident._base_regressor(form)(smp.q, smp.qd, smp.qdd)  # (N, nq, nb)
    n, nq, nb = Y.shape
    A, b = Y.reshape(n * nq, nb), smp.u.reshape(-1)
    x0 = np.linalg.lstsq(A, b, rcond=None)[0]
    res = smp.u - Y @ x0
    sigma = np.sqrt(np.sum(res ** 2, axis=0) / (n - nb / nq))
    w = np.tile(1.0 / sigma, n)
    x = np.linalg.lstsq(A * w[:, None], b * w, rcond=None)[0]
    np.testing.assert_allclose(r.sigma, sigma, rtol=1e-9)
    np.testing.assert_allclose(r.pi_b_ls, x, rtol=1e-9, atol=1e-12 * np.max(np.abs(x)))
    np.testing.assert_allclose(r.rms_ls, np.sqrt(np.mean((smp.u - Y @ x) ** 2, axis=0)),
                               rtol=1e-9)
    np.testing.assert_allclose(r.u_fit, Y @ r.pi_b, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("derivatives", [False, True], ids=["filtered", "as logged"])
def test_chunks_give_the_fit_of_the_whole_log(tmp_path: Path, derivatives: bool,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunks of ~1000 samples (the filtered ones as long as their margin of
    CHUNK_PERIODS periods of the cut-off on either side) against one chunk: the same
    base parameters and residuals to rtol 1e-9; the std to 1e-6 (the covariance goes
    with the square of the condition number, ~1e4 here: measured 2.8e-8)."""
    path = tmp_path / "log.csv"
    arm3_log(path, 8000, derivatives=derivatives)
    robot = ROOT / "examples" / "arm3.yaml"
    whole = ctcgen.identify(robot, [path], consistent=False)
    monkeypatch.setattr(ident, "CHUNK_VALUES", 1000 * 3 * 20)
    monkeypatch.setattr(ident, "CHUNK_MARGINS", 1)
    calls = []
    original = ident._accumulate

    def counting(*args, **kwargs):  # type: ignore[no-untyped-def]
        out = original(*args, **kwargs)
        calls.append(ident._chunks(args[0], 3, 20))
        return out
    monkeypatch.setattr(ident, "_accumulate", counting)
    chunked = ctcgen.identify(robot, [path], consistent=False)
    size, margin, count = calls[0]
    assert count > 2 * size  # several chunks
    assert (margin == 0) == derivatives
    for name in ("pi_b_ls", "sigma", "rms_ls", "rms_description", "u_fit"):
        np.testing.assert_allclose(getattr(chunked, name), getattr(whole, name), rtol=1e-9,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_allclose(chunked.std, whole.std, rtol=1e-6)


def test_memory_does_not_hold_the_whole_regressor(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """arm3 (nq 3, nb 20), 40 000 samples: the whole base regressor is 19 MB. numpy's
    allocations (tracemalloc) peak, in chunks of 2000 samples, below the regressor's size and
    below a third of the peak of the same fit in one chunk (which holds the regressor and
    its filtered copy). The rest of the peak is the per-sample estimates (q, qd, qdd, u
    and their filtered copies), which the chunks do not bound yet (issue 25 section 3)."""
    path = tmp_path / "log.csv"
    n = 40_000
    arm3_log(path, n, derivatives=True)
    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    from ctcgen.commands.logs import read_log

    log = read_log(path, desc)
    whole = n * 3 * 20 * 8

    def peak(chunk: int) -> int:
        monkeypatch.setattr(ident, "CHUNK_VALUES", chunk * 3 * 20)
        tracemalloc.start()
        try:
            ctcgen.identify(desc, [log], consistent=False)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    chunked, one_chunk = peak(2000), peak(n)
    assert one_chunk > whole, (one_chunk, whole)  # the measure sees the regressor
    assert chunked < whole, (chunked, whole)
    assert chunked < one_chunk / 3, (chunked, one_chunk)


def filtered_arm3(tmp_path: Path, n: int) -> tuple[object, object]:
    """arm3's description and a log of n samples without qd/qdd (filtered), read."""
    from ctcgen.commands.logs import read_log

    path = tmp_path / f"log{n}.csv"
    arm3_log(path, n, derivatives=False)
    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    return desc, read_log(path, desc)


def test_block_estimates_equal_the_whole_log_s(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """q, qd, qdd estimated in blocks of 1500 rows (each low-passed with a margin of
    FILTER_PERIODS periods of the cut-off) equal the whole log's to 1e-9 of each joint's
    largest value (what differs is the roundoff of the Butterworth filter, whose poles
    lie near the unit circle at this cut-off), and the equations used
    (velocity reversals) are the same; so are the Welch bands that set the cut-off,
    from 30 segments in blocks of 3."""
    from ctcgen.commands import logs

    _, log = filtered_arm3(tmp_path, 8000)
    whole = logs.estimate(log)
    monkeypatch.setattr(logs, "WELCH_SEGMENT", 512)
    bands = logs.joint_bands(log.q, whole.filter.rate)
    monkeypatch.setattr(logs, "ESTIMATE_BLOCK", 1500)
    monkeypatch.setattr(logs, "WELCH_BLOCK", 3)
    np.testing.assert_array_equal(logs.joint_bands(log.q, whole.filter.rate), bands)
    monkeypatch.setattr(logs, "WELCH_SEGMENT", 4096)
    blocked = logs.estimate(log)
    assert blocked.filter == whole.filter
    for a, b in ((0, 8000), (700, 5100), (4444, 8000)):
        est = blocked.rows(a, b)
        for name in ("q", "qd", "qdd"):
            ref = getattr(whole, name)
            scale = np.max(np.abs(ref), axis=0)
            np.testing.assert_allclose(getattr(est, name) / scale, ref[a:b] / scale, rtol=0,
                                       atol=1e-9, err_msg=name)
        assert np.array_equal(est.use, whole.use[a:b])


def test_a_log_in_small_blocks_identifies_as_in_one(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """The same filtered log identified with its estimates in blocks of 1500 rows and the
    regressor in chunks of 1000 samples, against one block and one chunk: the base
    parameters to rtol 1e-7 (the estimates' roundoff times the condition number of the
    fit), residuals and sigma to 1e-9."""
    from ctcgen.commands import logs

    desc, log = filtered_arm3(tmp_path, 8000)
    whole = ctcgen.identify(desc, [log], consistent=False)
    monkeypatch.setattr(logs, "ESTIMATE_BLOCK", 1500)
    monkeypatch.setattr(ident, "CHUNK_VALUES", 1000 * 3 * 20)
    monkeypatch.setattr(ident, "CHUNK_MARGINS", 1)
    small = ctcgen.identify(desc, [log], consistent=False)
    np.testing.assert_allclose(small.pi_b_ls, whole.pi_b_ls, rtol=1e-7,
                               atol=1e-12 * np.max(np.abs(whole.pi_b_ls)))
    for name in ("sigma", "rms_ls", "rms_description"):
        np.testing.assert_allclose(getattr(small, name), getattr(whole, name), rtol=1e-9,
                                   err_msg=name)
    assert small.filters == whole.filters


def test_memory_beyond_the_log_does_not_grow_with_it(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """numpy's allocations (tracemalloc) while identifying a read, filtered log of arm3
    (the log's own arrays allocated before): a log 4 times longer adds less than 6
    doubles per added sample (measured 1.75: the checks' per-column temporaries), where
    the whole log's estimates held at once (ESTIMATE_BLOCK above the log's length) add
    9.6."""
    from ctcgen.commands import logs

    monkeypatch.setattr(logs, "ESTIMATE_BLOCK", 4096)
    monkeypatch.setattr(ident, "CHUNK_VALUES", 2000 * 3 * 20)
    monkeypatch.setattr(ident, "CHUNK_MARGINS", 1)
    monkeypatch.setattr(ident, "PLOT_SAMPLES", 1000)

    def peak(n: int) -> int:
        desc, log = filtered_arm3(tmp_path, n)
        tracemalloc.start()
        try:
            ctcgen.identify(desc, [log], consistent=False)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    desc, log = filtered_arm3(tmp_path, 10_000)
    ctcgen.identify(desc, [log], consistent=False)  # imports and caches, not traced
    short, long = peak(10_000), peak(40_000)
    per_sample = (long - short) / 30_000 / 8
    assert per_sample < 6, per_sample
