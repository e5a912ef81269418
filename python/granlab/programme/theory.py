"""The sliding-plane theory of mu_M (the study's Eq. 9) for the report.

The worker evaluates it once per job, at the job's last (or limit) cycle
(docs/physics.md, "Theory"). The study's Table II gives phi_min at cycle 1
as well, so the report evaluates the same closed form on any cycle's
angle histogram. The integral is exact bin by bin: on a bin of constant
density the antiderivative of tan(2/3 [phi_m - phi + pi/4]) is
F(phi) = 3/2 ln sin(2/3 (phi - phi_s)), phi_s = phi_m - pi/2.
A test checks this against the worker's phi_min at the last cycle.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np


def _limits(mu: float):
    phi_m = math.atan(mu)
    phi_s = phi_m - math.pi / 2
    upper = min(phi_m + math.pi / 4, math.pi / 2)
    return phi_m, phi_s, upper


def _F(phi: np.ndarray, phi_s: float) -> np.ndarray:
    return 1.5 * np.log(np.sin(2.0 / 3.0 * (phi - phi_s)))


def theory(mu: float, counts: Sequence[float], phi_min: float) -> float:
    """<mu_M>(phi_min) for contact-angle counts over [-pi/2, pi/2) (angles from the vertical)."""
    p = np.asarray(counts, dtype=float)
    if p.sum() <= 0:
        return math.nan
    p = p / p.sum()
    _, phi_s, upper = _limits(mu)
    if not phi_s < phi_min <= upper:
        return math.nan
    n = len(p)
    w = math.pi / n
    lo = -math.pi / 2 + w * np.arange(n)
    a = np.clip(lo, phi_min, upper)
    b = np.clip(lo + w, phi_min, upper)
    keep = (b > a) & (p > 0)
    if not keep.any():
        return 0.0
    return float(np.sum(p[keep] / w * (_F(b[keep], phi_s) - _F(a[keep], phi_s))))


def solve_phi_min(mu: float, counts: Sequence[float], mu_m: float) -> Optional[float]:
    """The phi_min (radians) at which the theory equals ``mu_m``, or None when none does.

    The theory falls monotonically in phi_min on (phi_s, upper], so bisection
    cannot miss the root; a flat stretch (empty bins) gives its upper end."""
    if not (math.isfinite(mu) and math.isfinite(mu_m)) or mu_m < 0:
        return None
    _, phi_s, upper = _limits(mu)
    lo, hi = phi_s + 1e-12, upper
    if theory(mu, counts, lo) < mu_m:
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if theory(mu, counts, mid) >= mu_m:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return lo
