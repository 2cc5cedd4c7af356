"""The shared Gauss-Legendre rule (core/medium/quadrature.py)."""
from __future__ import annotations

import numpy as np
import pytest

from skybake.core.medium.quadrature import gauss_legendre


@pytest.mark.parametrize("n", [1, 2, 5, 16, 48])
def test_the_rule_integrates_polynomials_up_to_degree_2n_minus_1(n):
    x, w = gauss_legendre(n)
    assert x.shape == w.shape == (n,)
    for k in range(2 * n):
        exact = 0.0 if k % 2 else 2.0 / (k + 1)          # int_-1^1 x^k dx
        assert abs(np.sum(w * x ** k) - exact) < 1e-12
    if 1 < n <= 5:                                        # and not degree 2n
        assert abs(np.sum(w * x ** (2 * n)) - 2.0 / (2 * n + 1)) > 1e-9


def test_the_rule_is_computed_once_and_cannot_be_changed_by_a_caller():
    a = gauss_legendre(12)
    assert gauss_legendre(12) is a
    with pytest.raises(ValueError):
        a[0][0] = 0.0
    assert a[0][0] < 0


@pytest.mark.parametrize("n", [0, -3])
def test_an_order_below_one_is_refused_naming_it(n):
    with pytest.raises(ValueError, match=f"n = {n}"):
        gauss_legendre(n)
