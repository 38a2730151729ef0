"""The constants of NAME.c's own cos and sin of the joint positions.

``NAME_sincos`` (templates/c/_sincos.c.j2) fills t = [cos q; sin q] for the expression
code, in portable C99 that gcc and clang vectorise over the joints (no libm call, no
branch in the loop), in the portable ``NAME.c`` and the Python extension alike, so both
give the same numbers on every host. Per joint:

1. n = nearest integer to q 2/pi (adding and subtracting 1.5 2^52, 1.5 2^23 in float:
   IEEE round to nearest, no excess precision: C99's casts and assignments round);
2. r + r_lo = q - n pi/2 (Cody and Waite): pi/2 = C1 + C2 + C3 + C4, where C1, C2 and C3
   have ``split_bits`` significant bits each, so that n C1, n C2 and n C3 are exact for
   |n| <= 2^(mantissa - split_bits); q - n C1 is exact (Sterbenz), the next two terms
   are added exactly (Knuth's TwoSum), and only the tail (e + e2) - n C4 is rounded,
   far below the smallest |q - n pi/2| of any representable q in the range;
3. cos r and sin r by minimax polynomials on [-pi/4, pi/4] with the tail r_lo folded in
   (FreeBSD msun's k_sin.c and k_cos.c coefficients, from Sun's fdlibm, in double;
   Cephes' sinf.c and cosf.c coefficients, by S. L. Moshier, in float);
4. the quadrant n mod 4 picks and signs them by selects, not branches.

|q| above ``limit`` (2^18 pi in double, 2^7 pi in float), an infinity or a NaN at any
joint: the whole vector is evaluated by libm instead (one test after the loop).
``NAME_LIBM_TRIG`` defined at compile time uses libm only. Accuracy against a
correctly rounded reference (bench/trig_accuracy.c; docs/performance.md): at most
``ulp`` units in the last place over the range.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .plan import c_literal


@dataclass(frozen=True)
class SincosConstants:
    """The constants of one precision, as the C literals NAME.c prints (hex: exact)."""

    mantissa: int  #: significant bits of the real type
    split_bits: int  #: significant bits of C1, C2, C3
    limit: str  #: |q| <= limit: the reduction is exact enough; above it, libm
    limit_doc: str  #: ``limit`` in words
    two_over_pi: str
    shift: str  #: 1.5 2^(mantissa - 1): (y + shift) - shift rounds y to an integer
    pio2: tuple[str, str, str, str]  #: C1 + C2 + C3 + C4 = pi/2
    sin: tuple[str, ...]  #: sin r = r + S1 r^3 + S2 r^5 + ...
    cos: tuple[str, ...]  #: cos r = 1 - r^2/2 + K1 r^4 + K2 r^6 + ...
    source: str  #: where the polynomial coefficients come from
    ulp: str  #: the measured bound, as documented


DOUBLE = SincosConstants(
    mantissa=53, split_bits=33, limit="0x1.921fb54442d18p+19", limit_doc="2^18 pi",
    two_over_pi="0x1.45f306dc9c883p-1", shift="0x1.8p+52",
    pio2=("0x1.921fb544p+0", "0x1.0b4611a6p-34", "0x1.3198a2ep-69", "0x1.b839a252049c1p-104"),
    sin=("-0x1.5555555555549p-3", "0x1.111111110f8a6p-7", "-0x1.a01a019c161d5p-13",
         "0x1.71de357b1fe7dp-19", "-0x1.ae5e68a2b9cebp-26", "0x1.5d93a5acfd57cp-33"),
    cos=("0x1.555555555554cp-5", "-0x1.6c16c16c15177p-10", "0x1.a01a019cb1590p-16",
         "-0x1.27e4f809c52adp-22", "0x1.1ee9ebdb4b1c4p-29", "-0x1.8fae9be8838d4p-37"),
    source="FreeBSD msun's k_sin.c and k_cos.c, from Sun's fdlibm", ulp="1")

FLOAT = SincosConstants(
    mantissa=24, split_bits=16, limit="0x1.921fb6p+7f", limit_doc="2^7 pi",
    two_over_pi="0x1.45f306p-1f", shift="0x1.8p+23f",
    pio2=("0x1.922p+0f", "-0x1.2aeep-18f", "-0x1.e974p-35f", "0x1.1a6264p-54f"),
    sin=("-1.6666654611e-1f", "8.3321608736e-3f", "-1.9515295891e-4f"),
    cos=("4.166664568298827e-2f", "-1.388731625493765e-3f", "2.443315711809948e-5f"),
    source="Cephes' sinf.c and cosf.c, by S. L. Moshier", ulp="1")

#: By real type.
CONSTANTS = {"double": DOUBLE, "float": FLOAT}

#: The loop runs over the joints padded to a multiple of this (with zeros), so that a
#: compiler vectorises it without a scalar remainder (gcc -O2's cost model asks that).
LANES = 4


def _horner(z: str, coefficients: list[str]) -> str:
    """c0 + z (c1 + z (c2 + ...)) as C."""
    text = coefficients[-1]
    for c in reversed(coefficients[:-1]):
        text = f"{c} + {z} * {text}" if text == coefficients[-1] else f"{c} + {z} * ({text})"
    return text


def sincos_context(real: str, nq: int) -> dict[str, Any]:
    """What templates/c/_sincos.c.j2 prints for ``real`` and ``nq`` joints."""
    k = CONSTANTS[real]
    return {"vector_lanes": nq // LANES * LANES, "multiple": LANES, "limit": k.limit,
            "limit_doc": k.limit_doc, "two_over_pi": k.two_over_pi, "shift": k.shift,
            "pio2": k.pio2, "source": k.source, "ulp": k.ulp,
            "coefficients": [(f"S{i + 1}", c) for i, c in enumerate(k.sin)]
            + [(f"K{i + 1}", c) for i, c in enumerate(k.cos)],
            "sin_rest": _horner("z", [f"S{i + 1}" for i in range(1, len(k.sin))]),
            "cos_poly": _horner("z", [f"K{i + 1}" for i in range(len(k.cos))]),
            "max_n": 2 ** (k.mantissa - k.split_bits),
            "shift_doc": f"1.5 2^{k.mantissa - 1}", "four": c_literal(4.0, real),
            "quarter": c_literal(0.25, real)}

