"""NAME.c's own cos and sin of the joint positions (NAME_sincos, templates/c/_sincos.c.j2),
compiled alone (ctcgen.codegen.emit.standalone_sincos, 8 joints) and called through
ctypes: within 1 ulp of mpmath's values over its range in double and in float (the bound
the generated comment and docs/performance.md state; bench/trig_accuracy.c measures the
maximum on millions of points), exactly libm's values for every joint when one is outside
the range or not finite, and the constants of its Cody-Waite reduction as documented."""
from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest

from ctcgen.bindings.build import find_compiler
from ctcgen.codegen.emit import standalone_sincos
from ctcgen.codegen.trig import CONSTANTS

NQ = 8
CTYPE = {"double": (ctypes.c_double, np.float64), "float": (ctypes.c_float, np.float32)}


def _compile(real: str, folder: Path, libm: bool) -> ctypes.CDLL:
    src = folder / f"trig_{real}_{'libm' if libm else 'own'}.c"
    src.write_text(standalone_sincos(real, NQ, "tt"))
    lib = src.with_suffix(".so")
    subprocess.run([*find_compiler(), "-O2", "-std=c99", "-fPIC", "-shared",
                    *(["-DTT_LIBM_TRIG"] if libm else []), str(src), "-o", str(lib), "-lm"],
                   check=True, capture_output=True)
    return ctypes.CDLL(str(lib))


@pytest.fixture(scope="module", params=["double", "float"])
def trig(request, tmp_path_factory):
    """(real, own(q) -> (cos, sin), libm(q) -> (cos, sin)) for vectors of any length."""
    real = request.param
    folder = tmp_path_factory.mktemp(f"trig_{real}")
    ctype, dtype = CTYPE[real]

    def caller(lib):
        fn = lib.tt_trig
        fn.restype = None
        fn.argtypes = [ctypes.POINTER(ctype), ctypes.POINTER(ctype)]

        def call(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            q = np.asarray(q, dtype=dtype)
            pad = np.zeros(-len(q) % NQ, dtype=dtype)
            c, s = [], []
            for row in np.concatenate([q, pad]).reshape(-1, NQ):
                block = np.ascontiguousarray(row)
                t = np.empty(2 * NQ, dtype=dtype)
                fn(block.ctypes.data_as(ctypes.POINTER(ctype)),
                   t.ctypes.data_as(ctypes.POINTER(ctype)))
                c.append(t[:NQ])
                s.append(t[NQ:])
            return np.concatenate(c)[:len(q)], np.concatenate(s)[:len(q)]
        return call

    return real, caller(_compile(real, folder, False)), caller(_compile(real, folder, True))


def _inputs(real: str) -> np.ndarray:
    """A grid over the whole range and over a few turns, the representable angles nearest
    n pi/2 (where the reduction cancels most) for the first n and the last ones in range,
    and small, subnormal and signed-zero angles."""
    k = CONSTANTS[real]
    dtype = CTYPE[real][1]
    limit = float.fromhex(k.limit.removesuffix("f"))
    mpmath.mp.prec = 200
    top = int(limit / (np.pi / 2))
    ns = [*range(1, 400), *range(top - 200, top + 1)]
    near = [float(mpmath.mpf(n) * mpmath.pi / 2) for n in ns]
    near = np.array(near, dtype=dtype)
    x = np.concatenate([np.linspace(-limit, limit, 1201, dtype=dtype),
                        np.linspace(-7.0, 7.0, 1201, dtype=dtype),
                        near, -near, np.nextafter(near, dtype(np.inf)),
                        np.array([0.0, -0.0, 1e-30, -1e-30, 1e-5, np.pi / 4, -np.pi / 4,
                                  np.finfo(dtype).smallest_subnormal, limit, -limit],
                                 dtype=dtype)])
    return x[np.abs(x) <= limit]


def _ulps(got: np.ndarray, x: np.ndarray, f, mantissa: int, emin: int) -> np.ndarray:
    """|got - f(x)| in ulp of the exact f(x) (mpmath at 200 bits)."""
    out = []
    for g, xi in zip(got, x):
        exact = f(mpmath.mpf(float(xi)))
        if exact == 0:
            out.append(0.0 if g == 0 else np.inf)
            continue
        e = max(int(mpmath.floor(mpmath.log(abs(exact), 2))), emin)
        out.append(float(abs(mpmath.mpf(float(g)) - exact) / mpmath.mpf(2) ** (e - mantissa + 1)))
    return np.array(out)


def test_within_one_ulp_over_the_range(trig) -> None:
    """Max error over the inputs <= 1 ulp in double and in float (measured maxima, on
    millions of points, in docs/performance.md: below 0.8 ulp in both)."""
    real, own, _ = trig
    x = _inputs(real)
    c, s = own(x)
    mantissa, emin = (53, -1022) if real == "double" else (24, -126)
    mpmath.mp.prec = 200
    err_c = _ulps(c, x, mpmath.cos, mantissa, emin)
    err_s = _ulps(s, x, mpmath.sin, mantissa, emin)
    assert err_c.max() <= 1.0, (real, x[err_c.argmax()], err_c.max())
    assert err_s.max() <= 1.0, (real, x[err_s.argmax()], err_s.max())


def test_own_routine_is_not_libm_and_keeps_signed_zero(trig) -> None:
    """Inside the range the values are the routine's own (they differ from libm's in the
    last bit somewhere on the grid), and sin(-0) = -0, cos(+-0) = 1."""
    real, own, libm = trig
    x = _inputs(real)
    c, s = own(x)
    lc, ls = libm(x)
    assert np.any(c != lc) or np.any(s != ls)
    c0, s0 = own(np.array([-0.0, 0.0]))
    assert list(c0) == [1.0, 1.0]
    assert np.signbit(s0[0]) and not np.signbit(s0[1]) and not s0.any()


@pytest.mark.parametrize("bad", ["above", "inf", "nan"])
def test_one_joint_outside_the_range_gives_libm_for_all(trig, bad: str) -> None:
    """One joint beyond the range (or infinite, or NaN) and every joint of the vector is
    libm's value, bit for bit; just inside the range, the routine's own again."""
    real, own, libm = trig
    dtype = CTYPE[real][1]
    limit = dtype(float.fromhex(CONSTANTS[real].limit.removesuffix("f")))
    x = np.linspace(-3.0, 3.0, NQ).astype(dtype)
    x[5] = {"above": np.nextafter(limit, dtype(np.inf)), "inf": np.inf, "nan": np.nan}[bad]
    got, want = own(x), libm(x)
    for g, w in zip(got, want):
        assert g.tobytes() == w.tobytes()
    x[5] = limit
    assert np.isfinite(own(x)[0]).all()


def test_reduction_constants() -> None:
    """pi/2 = C1 + C2 + C3 + C4 to far below the last term's ulp; C1, C2 and C3 have at most
    split_bits significant bits, so that n C_i is exact for |n| <= 2^(mantissa -
    split_bits), and the range keeps |n| = nearest(q 2/pi) within that."""
    mpmath.mp.prec = 300
    for real, k in CONSTANTS.items():
        c = [mpmath.mpf(float.fromhex(v.removesuffix("f"))) for v in k.pio2]
        for v in k.pio2:  # representable in the real type
            x = float.fromhex(v.removesuffix("f"))
            assert real == "double" or float(np.float32(x)) == x, v
        assert abs(sum(c) - mpmath.pi / 2) < abs(c[3]) * mpmath.mpf(2) ** -(k.mantissa - 1)
        for ci in c[:3]:
            m, _ = mpmath.frexp(abs(ci))
            assert (m * mpmath.mpf(2) ** k.split_bits) % 1 == 0, (real, ci)
        limit = float.fromhex(k.limit.removesuffix("f"))
        assert round(limit * 2 / np.pi) <= 2 ** (k.mantissa - k.split_bits)
