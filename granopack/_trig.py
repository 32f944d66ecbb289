"""The arcsine and tangent of the 2D granocentric model, in NumPy: fdlibm's algorithms, the
twins of ``trig::asin01`` and ``trig::tan_quadrant`` in ``granopack/_granocentric.cpp``.

The model's angles (Eq. 1) and cell triangles (Eq. 4) need asin on [0, 1] and tan on [0, π/2].
The platform's libm is not used for them: its bits differ between libraries and CPU variants
(glibc picks an FMA variant at run time) and its scalar calls were a third of the sampler's
time. These functions evaluate fdlibm's (Sun Microsystems, 1993: e_asin.c, k_tan.c; "Permission
to use, copy, modify, and distribute this software is freely granted, provided that this notice
is preserved") rational and polynomial approximations with its constants, every branch computed
and the one fdlibm takes selected, operation for operation as the compiled kernel (the same
IEEE operations in the same order, no fused multiply-adds), so that both give the same bits
(``tests/test_granocentric_trig.py``). One change from fdlibm: y > π/4 is reduced to y − π/2 in
double-double arithmetic with π/2 in three parts (e_rem_pio2.c's), accurate to ~2⁻¹²⁰ for every
double y ≤ fl(π/2). Error: below 1 ulp, as fdlibm documents, and as measured against 50-digit
references (``docs/model.md``, Speed).
"""
from __future__ import annotations

import numpy as np

_F = float.fromhex
PIO2_HI, PIO2_LO = _F("0x1.921fb54442d18p+0"), _F("0x1.1a62633145c07p-54")
PIO4_HI, PIO4_LO = _F("0x1.921fb54442d18p-1"), _F("0x1.1a62633145c07p-55")
_PS = [_F(h) for h in ("0x1.5555555555555p-3", "-0x1.4d61203eb6f7dp-2", "0x1.9c1550e884455p-3",
                       "-0x1.48228b5688f3bp-5", "0x1.9efe07501b288p-11", "0x1.23de10dfdf709p-15")]
_QS = [_F(h) for h in ("-0x1.33a271c8a2d4bp+1", "0x1.02ae59c598ac8p+1", "-0x1.6066c1b8d0159p-1",
                       "0x1.3b8c5b12e9282p-4")]
ASIN_NEAR = _F("0x1.f3333p-1")  # fdlibm's 0x3fef3333: x > 0.975
_T = [_F(h) for h in ("0x1.5555555555563p-2", "0x1.111111110fe7ap-3", "0x1.ba1ba1bb341fep-5",
                      "0x1.664f48406d637p-6", "0x1.226e3e96e8493p-7", "0x1.d6d22c9560328p-9",
                      "0x1.7dbc8fee08315p-10", "0x1.344d8f2f26501p-11", "0x1.026f71a8d1068p-12",
                      "0x1.47e88a03792a6p-14", "0x1.2b80f32f0a7e9p-14", "-0x1.375cbdb605373p-16",
                      "0x1.b2a7074bf7ad4p-16")]
PIO2_1, PIO2_2, PIO2_2T = _F("0x1.921fb544p+0"), _F("0x1.0b4611a6p-34"), _F("0x1.3198a2e037073p-69")
TAN_BIG = _F("0x1.59428p-1")  # fdlibm's 0x3FE59428: |x| >= 0.6744
TAN_REDUCE = _F("0x1.921fcp-1")  # s_tan.c's 0x3fe921fb: |x| > π/4 is reduced
_HIGH_WORD = np.uint64(0xFFFFFFFF00000000)


def _low_cleared(v: np.ndarray) -> np.ndarray:
    """fdlibm's SET_LOW_WORD(v, 0): v with the low 32 bits of its representation zeroed."""
    return (np.ascontiguousarray(v).view(np.uint64) & _HIGH_WORD).view(np.float64)


def _horner(t: np.ndarray, coefficients) -> np.ndarray:
    """c0 + t·(c1 + t·(c2 + ...)), innermost first."""
    acc = np.full_like(t, coefficients[-1])
    for c in coefficients[-2::-1]:
        acc *= t
        acc += c
    return acc


def _into(out: np.ndarray | None, result: np.ndarray) -> np.ndarray:
    if out is None:
        return result
    np.copyto(out, result)
    return out


def asin(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """arcsin of each x in [0, 1] (or NaN), rad: fdlibm's e_asin.c without branches.

    `x`: float64 array of any shape; written into `out` if given (it may be `x`).
    """
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        small = x < 0.5
        t = np.where(small, x * x, (1.0 - x) * 0.5)
        p = t * _horner(t, _PS)
        q = t * _horner(t, _QS) + 1.0
        r = p / q
        s = np.sqrt(t)
        near = PIO2_HI - (2.0 * (s + s * r) - PIO2_LO)
        w = _low_cleared(s)  # w + c = sqrt(t)
        c = (t - w * w) / (s + w)
        mid = PIO4_HI - ((2.0 * s * r - (PIO2_LO - 2.0 * c)) - (PIO4_HI - 2.0 * w))
        below = x + x * r
        result = np.where(small, below, np.where(x >= ASIN_NEAR, near, mid))
    return _into(out, result)


def tan(y: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """tan of each y in [0, fl(π/2)] (or NaN): fdlibm's k_tan.c on y, or on y − π/2 as −1/tan.

    `y`: float64 array of any shape; written into `out` if given (it may be `y`).
    """
    y = np.asarray(y, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        red = y >= TAN_REDUCE
        r1 = y - PIO2_1  # exact (Sterbenz) where it is used
        t = r1 - PIO2_2  # two-sum of r1 and -PIO2_2, then - PIO2_2T
        bv = t - r1
        e = ((r1 - (t - bv)) + (-PIO2_2 - bv)) - PIO2_2T
        h = t + e  # fast two-sum
        lo = (t - h) + e
        x0 = np.where(red, h, y)
        y0 = np.where(red, lo, 0.0)
        one = np.where(red, -1.0, 1.0)  # fdlibm's iy, and the sign of x0
        big = np.abs(x0) >= TAN_BIG
        xb = (PIO4_HI - x0 * one) + (PIO4_LO - y0 * one)
        x = np.where(big, xb, x0)
        yt = np.where(big, 0.0, y0)
        z = x * x
        w = z * z
        r = _horner(w, _T[1::2])
        v = z * _horner(w, _T[2::2])
        s = z * x
        r = yt + z * (s * (r + v) + yt)
        r += _T[0] * s
        ww = x + r
        # one division for fdlibm's two: w²/(w + iy) where big, -1/w (reduced, not big) otherwise
        q = np.where(big, ww * ww, -1.0) / np.where(big, ww + one, ww)
        bigv = one * (one - 2.0 * (x - (q - r)))
        zc = _low_cleared(ww)  # -1/(x + r), accurately
        vv = r - (zc - x)
        tc = _low_cleared(q)
        sc = 1.0 + tc * zc
        odd = tc + q * (sc + tc * vv)
        result = np.where(big, bigv, np.where(red, odd, ww))
    return _into(out, result)
