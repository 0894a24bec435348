"""Number-to-text helpers shared by the compiled text writers of the exporters (obj.py, usd.py).

Plain functions: a kernel lists them as `hairgen.jit.Kernel` helpers and imports them by the
same name, so they are compiled with it. Each writes ASCII bytes into a preallocated uint8 buffer
at a position and returns the position after what it wrote.
"""

from __future__ import annotations

ZERO = 48  # '0'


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
