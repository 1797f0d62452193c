"""The fixed point's reciprocal guess and its error bound, against dense sampling.

``_quad_max`` bounds ``|1 - c0 d - c1 d^2|`` over a segment from its endpoints and vertex; the
Newton steps' error bound rests on it, so it must never be below the true maximum (an
under-estimate would make every later bound unsound) and should be that maximum.
"""

from __future__ import annotations

import numpy as np
import pytest

from derive.codegen.fixed_point.approximations import _linear_guess, _quad_max


@pytest.mark.parametrize("seed", range(5))
def test_the_quadratics_maximum_is_the_dense_samples_maximum(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        a = rng.uniform(0.1, 4.0)
        b = a * rng.uniform(1.01, 3.0)
        c0, c1 = rng.uniform(-3, 3), rng.uniform(-3, 3)
        if rng.random() < 0.5:  # the guess the generator uses on [a, b]
            c0, c1 = _linear_guess(a, b)
        d = np.linspace(a, b, 20001)
        dense = np.abs(1 - c0 * d - c1 * d * d).max()
        bound = _quad_max(c0, c1, a, b)
        assert bound >= dense - 1e-12
        assert bound <= dense + 1e-6 * max(1.0, dense)
