"""Warm-started superellipse contact (time loop) == full common-normal search."""
import math

import numpy as np
import pytest

from dem_kernel.superellipse import contact_superellipse
from dem_kernel.warm_contact import SEP_SHIFT, contact_warm


@pytest.mark.parametrize("eps", [1.0, 0.7])
def test_random_walk_warm_equals_full(eps):
    rng = np.random.default_rng(11)
    ai, bi, aj, bj = 5e-3, 3.3e-3, 4e-3, 2.7e-3
    l = np.array([0.0075, 0.001])
    thi, thj = 0.3, -0.8
    cache = (math.nan, 0.0)
    n_contact = n_sep = 0
    for step in range(3000):
        l += rng.normal(0, 2e-5, 2)
        thi += rng.normal(0, 2e-3)
        thj += rng.normal(0, 2e-3)
        if np.linalg.norm(l) > 0.0095:
            l *= 0.99
        if np.linalg.norm(l) < 0.004:
            l *= 1.01
        full = contact_superellipse(l[0], l[1], thi, ai, bi, eps, thj, aj, bj, eps)
        warm = contact_warm(l[0], l[1], thi, ai, bi, eps, thj, aj, bj, eps, *cache)
        cache = warm[7:]
        assert (full[0] > 0) == (warm[0] > 0)
        if full[0] > 0:
            n_contact += 1
            assert np.allclose(warm[:7], full, rtol=1e-7, atol=1e-12)
        else:
            n_sep += 1
    assert n_contact > 200 and n_sep > 200


def test_cache_encodings():
    full = contact_superellipse(0.0075, 0.0, 0.0, 5e-3, 3e-3, 1.0, 0.0, 4e-3, 2e-3, 1.0)
    w = contact_warm(0.0075, 0.0, 0.0, 5e-3, 3e-3, 1.0, 0.0, 4e-3, 2e-3, 1.0, math.nan, 0.0)
    assert full[0] > 0 and w[7:] == pytest.approx((1.0, 0.0), abs=1e-12)  # contact: normal
    w = contact_warm(0.0095, 0.0, 0.0, 5e-3, 3e-3, 1.0, 0.0, 4e-3, 2e-3, 1.0, math.nan, 0.0)
    assert w[0] < 0 and w[7] > 2.0                                     # separating axis
    ax = np.array([w[7] - SEP_SHIFT, w[8]])
    assert np.linalg.norm(ax) == pytest.approx(1.0, abs=1e-12)
