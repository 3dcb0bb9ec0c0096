"""The fused multiply-add, a*b + c with one rounding (IEEE 754 fusedMultiplyAdd), as a plain function.

Python 3.11 has no ``math.fma``: here the exact value of a*b + c is formed from the operands' integer ratios
(every finite double is an integer times a power of two) and rounded once by Python's integer division, which rounds
correctly. Compiled code runs the processor's fused multiply-add instead (or libm's ``fma``, which rounds the same
way): :data:`f18_sil.core.kernels.INTRINSICS`.

Where the laws use it: :func:`f18_inner_ctrl.core.inner.matvec3`, the product of Eq. (31) in the order and with
the roundings of the BLAS kernel the results were first computed with, so that they no longer depend on which BLAS
a machine has.
"""

from __future__ import annotations

import math


def fma(a: float, b: float, c: float) -> float:
    """a*b + c rounded once to the nearest double (ties to even); the IEEE special cases as a*b + c gives them."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return a * b + c  # an infinite or nan factor: the product is what the exact one is
    if not math.isfinite(c):
        return c  # the exact product is finite (even where a*b rounds to inf)
    p = a * b
    if a == 0.0 or b == 0.0 or (c == 0.0 and p != 0.0):
        return p + c  # an exact product, or one rounding of it with nothing to add: what the exact sum rounds to
    na, da = a.as_integer_ratio()
    nb, db = b.as_integer_ratio()
    nc, dc = c.as_integer_ratio()
    num = na * nb * dc + nc * da * db
    if num == 0:  # an exact zero: its sign is that of a*b + c (-0 only when both terms are -0)
        return p + c
    try:
        return num / (da * db * dc)
    except OverflowError:  # beyond the largest double: rounds to inf
        return math.inf if num > 0 else -math.inf
