"""Per-run noise streams: the C equals the Python reference, normal, independent of chunks."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from omip.run import noise


def test_the_compiled_normals_are_the_references_bit_for_bit_tail_and_wedges_included():
    got = noise.runs(11, 40, np.array([1.0, 1.0, 2.5]), 6000)
    want = [noise.normals(11, k, 6000) for k in (40, 41, 42)]
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_array_equal(got[2], 2.5 * want[2])
    every = np.concatenate(want)
    assert (np.abs(every) > noise.R).sum() >= 3  # the tail's branch was taken
    # (about one draw in 80 goes to a wedge test: some 200 of them are compared here)
    assert np.isfinite(every).all()


def test_a_runs_numbers_do_not_depend_on_the_chunk_it_is_drawn_in():
    sigma = np.linspace(0.1, 1.0, 10)
    whole = noise.runs(3, 100, sigma, 50)
    np.testing.assert_array_equal(noise.runs(3, 104, sigma[4:7], 50), whole[4:7])
    np.testing.assert_array_equal(noise.runs(3, 100, sigma, 20), whole[:, :20])  # a prefix
    assert not np.array_equal(noise.runs(4, 100, sigma, 50), whole)  # the seed matters


def test_the_normals_are_standard_normal_and_the_runs_uncorrelated():
    x = noise.runs(1, 0, np.ones(100), 4000)
    flat = x.ravel()
    assert abs(flat.mean()) < 4 / math.sqrt(flat.size)
    assert abs(flat.std() - 1) < 0.005
    assert stats.kstest(flat, "norm").pvalue > 0.01
    tail = (np.abs(flat) > 3).mean()
    assert tail == pytest.approx(math.erfc(3 / math.sqrt(2)), rel=0.1)
    c = np.corrcoef(x[:20])
    assert np.abs(c[~np.eye(20, dtype=bool)]).max() < 0.08
    lag = np.corrcoef(flat[:-1], flat[1:])[0, 1]
    assert abs(lag) < 0.01


@pytest.mark.parametrize(("seed", "first"), [(-1, 0), (2**64, 0), (1, -1)])
def test_a_seed_or_run_index_out_of_range_is_refused(seed, first):
    with pytest.raises(ValueError, match="outside"):
        noise.runs(seed, first, np.ones(1), 4)


def test_the_ziggurat_closes_at_the_peak_and_its_base_holds_the_tail():
    """R and V are the 256-layer pair: the top layer ends at exp(0) = 1 with area V, and the
    base layer's area beyond R is the normal density's tail."""
    xs, fs = noise._layers()
    assert xs[noise.LAYERS - 1] * (1.0 - fs[noise.LAYERS - 1]) == pytest.approx(noise.V,
                                                                                rel=1e-8)
    tail = math.sqrt(math.pi / 2) * math.erfc(noise.R / math.sqrt(2))
    assert noise.V - noise.R * math.exp(-noise.R**2 / 2) == pytest.approx(tail, rel=1e-9)
    assert all(a > b for a, b in itertools.pairwise(xs))  # the layers narrow, base first


def test_without_a_compiler_the_runs_are_the_compiled_ones(monkeypatch):
    """The Python fallback of :func:`noise.runs` (no C compiler) gives the same numbers, each
    run scaled by its own sigma."""
    sigma = np.array([0.5, 1.0, 2.5, 0.0])
    compiled = noise.runs(5, 7, sigma, 300)
    monkeypatch.setattr(noise, "_library", lambda: None)
    np.testing.assert_array_equal(noise.runs(5, 7, sigma, 300), compiled)
