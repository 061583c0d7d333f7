"""The number a sum's terms share, as ``factor_terms`` pulls it out: used by the tree route's
:func:`.simplify.common_factor` and by the polynomial ring's display forms read from its terms
(:mod:`.trig_display`, which :mod:`.simplify` cannot be imported by: it imports the ring)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import sympy as sp

__all__ = ["rational_content"]


def rational_content(coeffs: Sequence[sp.Rational]) -> sp.Rational:
    """The number factored out of a sum with these coefficients, as ``factor_terms`` does:
    gcd of numerators over lcm of denominators, negative when every coefficient is; the
    denominator is left inside when that leaves some term an integer coefficient
    (``-2*(x/3 + 2*y)``, but ``(x + 2*y)/3``). Floating-point coefficients have no content
    but their common sign (1 or −1)."""
    if not all(c.is_Rational for c in coeffs):
        return sp.Integer(-1 if all(c < 0 for c in coeffs) else 1)
    nums = [abs(int(c.p)) for c in coeffs]
    dens = [int(c.q) for c in coeffs]
    g, lcm = math.gcd(*nums), math.lcm(*dens)
    sign = -1 if all(c < 0 for c in coeffs) else 1
    if lcm > 1 and any((c * lcm / g).is_Integer and (c / g).is_Integer for c in coeffs):
        return sp.Integer(sign * g)
    return sp.Rational(sign * g, lcm)
