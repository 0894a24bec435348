"""Number-to-text writers shared by the compiled text kernels of the exporters (obj.py, usd/).

Plain functions, compiled as `hairgen.jit.Kernel` helpers: a kernel lists every one it calls,
directly or through another (put_float32 calls float32_digits and put_signed, which calls
put_int: FLOAT32_HELPERS), and calls them by these names. Each writes ASCII bytes into a
preallocated uint8 buffer at a position and returns the position after what it wrote; the same
number always gives the same bytes (SPEC §6).
"""

from __future__ import annotations

import math

import numpy as np

ZERO = 48  # '0'
_DOT, _MINUS = 46, 45


def put_int(buf, pos, n):
    """Write the decimal digits of n >= 0 at buf[pos]; return the next position."""
    if n == 0:
        buf[pos] = ZERO
        return pos + 1
    digits = 0
    m = n
    while m > 0:
        digits += 1
        m //= 10
    for k in range(digits - 1, -1, -1):
        buf[pos + k] = ZERO + n % 10
        n //= 10
    return pos + digits


def put_signed(buf, pos, n):
    """Write the integer n (int64, |n| < 2^63) at buf[pos]; return the next position."""
    if n < 0:
        buf[pos] = _MINUS
        return put_int(buf, pos + 1, -n)
    return put_int(buf, pos, n)


def put_fixed6(buf, pos, x):
    """Write x with six decimals (e.g. -0.012500) at buf[pos]; return the next position."""
    q = np.int64(np.rint(abs(x) * 1e6))
    if x < 0 and q != 0:
        buf[pos] = _MINUS
        pos += 1
    pos = put_int(buf, pos, q // 1000000)
    buf[pos] = _DOT
    frac = q % 1000000
    for k in range(6, 0, -1):
        buf[pos + k] = ZERO + frac % 10
        frac //= 10
    return pos + 7


# put_float32. Floats are written so that pxr's reader gives back the same float32 bits:
# that reader parses a number with a '.' or an exponent to the correctly rounded double and
# casts that to float32 (two roundings), but an integer literal straight from int64 to float32,
# so hairgen writes integer literals only below 1e10 (exact as doubles: both paths agree).
# 10^k for k <= 22 is exact as a double, which makes d * 10^k (or d / 10^-k) for an integer
# d < 2^53 the correctly rounded double of the decimal: one IEEE operation on exact inputs.
_EXACT = np.array([float(10**k) for k in range(23)])
# 10^k (k = -64..63) and 2^k (k = -160..159) as the nearest doubles, at index k + 64 and
# k + 160: scale factors for finding digits, where no exactness is needed.
_P10 = np.array([1 / 10**-k if k < 0 else float(10**k) for k in range(-64, 64)])
_P2 = np.array([math.ldexp(1.0, k) for k in range(-160, 160)])
_LOG10_2 = math.log10(2.0)
_POSITIONAL = (-6, 10)  # decimal exponents written without 'e': 1e-6 <= |x| < 1e10


def float32_digits(x):
    """(digits, k, n) with x == float32(double(digits · 10^k)) as pxr parses it, for a finite
    float32 x > 0; digits (uint64) has n decimal digits (n <= 9): the first of the candidates
    round(x, p significant digits), p = 1..8, whose round trip can be checked exactly
    (|k| <= 22) and holds, else 9 significant digits, which always round-trip (they are within
    5e-9 relative of x; a float32 half-step is at least 3e-8 relative)."""
    a = np.float64(x)
    ex = math.frexp(a)[1]  # a in [2^(ex-1), 2^ex), so log10(a) is within 0.302 of that
    e = int(math.floor((ex - 1) * _LOG10_2))  # decimal exponent of the leading digit ...
    if a >= _P10[e + 65]:
        e += 1
    s = 0.0
    d9 = 0.0
    for _ in range(4):  # ... made sure of: 10^8 <= d9 < 10^9
        s = a * _P10[72 - e]  # x in units of its 9th significant digit
        d9 = np.rint(s)
        if d9 >= 1e9:
            e += 1
        elif d9 < 1e8:
            e -= 1
        else:
            break
    # Skip the p whose candidate cannot round-trip. In units of the 9th digit every decimal
    # that reads back as x lies within half a float32 step h of s (the wider step next to x:
    # below a power of two it is half as wide), plus slack far below one unit (s and the
    # reader's double are each good to ~1e-7 units). The p-digit candidate is the multiple of
    # 10^(9-p) nearest s, so it can only pass if (lo, hi] holds a multiple of 10^(9-p); with
    # none of 10^q there is none of 10^(q+1) either, so every p below the first such one fails.
    h = _P10[72 - e] * _P2[max(ex - 25, -150) + 160]
    lo = np.uint64(np.ceil(s - h - 1e-3) - 1)
    hi = np.uint64(np.floor(s + h + 1e-3))
    ten = np.uint64(10)  # (uint64 with int64 would make a float in numba)
    p = 9
    while p > 1 and lo // ten < hi // ten:  # a multiple of 10^(10-p) lies in (lo, hi]
        lo //= ten
        hi //= ten
        p -= 1
    for p in range(p, 9):
        k = e - p + 1
        if k < -22 or k > 22:
            continue
        d = np.rint(a * _P10[64 - k])
        back = d * _EXACT[k] if k >= 0 else d / _EXACT[-k]
        if np.float32(back) == x:
            return np.uint64(d), k, p + (d >= _EXACT[p])
    return np.uint64(d9), e - 8, 9


def put_float32(buf, pos, x):
    """Write the float32 x at buf[pos] (at most 17 bytes: "-0.00000123456789", "-1.23456789e-45");
    return the next position. The shortest digits pxr reads back to the same bits, trailing
    zeros stripped; "0" / "-0"; positional for 1e-6 <= |x| < 1e10, else "d.ddde-20" (pxr's
    style); "nan", "inf", "-inf" as pxr writes them."""
    if x != x:
        buf[pos], buf[pos + 1], buf[pos + 2] = 110, 97, 110  # nan
        return pos + 3
    if x < 0 or (x == 0 and np.signbit(x)):
        buf[pos] = _MINUS
        pos += 1
        x = -x
    if x == 0:
        buf[pos] = ZERO
        return pos + 1
    if x == np.inf:
        buf[pos], buf[pos + 1], buf[pos + 2] = 105, 110, 102  # inf
        return pos + 3
    n, k, nd = float32_digits(x)
    ten = np.uint64(10)  # (uint64 with int64 would make a float in numba)
    while n % ten == 0:
        n //= ten
        k += 1
        nd -= 1
    lead = k + nd - 1  # decimal exponent of the leading digit
    # The nd digits go to buf[start:], a point after the first `point` of them (none if
    # point == nd), around them what each notation adds.
    start, point = pos, nd
    exponent = lead < _POSITIONAL[0] or lead >= _POSITIONAL[1]
    if exponent:  # d.ddde<lead>
        point = 1
    elif k >= 0:  # an integer: the digits and k zeros
        for i in range(k):
            buf[pos + nd + i] = ZERO
    elif lead < 0:  # 0.000ddd
        buf[pos], buf[pos + 1] = ZERO, _DOT
        for i in range(2, 1 - lead):
            buf[pos + i] = ZERO
        start = pos + 1 - lead
    else:  # ddd.ddd
        point = lead + 1
    at = start + nd - 1
    if point < nd:
        buf[start + point] = _DOT
        at += 1
    end = at + 1
    for i in range(nd - 1, -1, -1):
        buf[at] = np.uint8(n % ten) + np.uint8(ZERO)
        n //= ten
        at -= 1
        if i == point:
            at -= 1
    if k > 0 and not exponent:
        end += k
    if exponent:
        buf[end] = 101  # e
        end = put_signed(buf, end + 1, lead)
    return end


FLOAT32_HELPERS = (put_int, put_signed, float32_digits, put_float32)
