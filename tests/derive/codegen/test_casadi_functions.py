"""The generated CasADi functions: loadable, as the manifest says, and equal to SymPy."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from derive.codegen import spec as SP
from derive.model import coupled, linearize, planar, wheels
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model.robot import paper
from tests.tiers import only
from tests.values import paper_port

HERE = Path(__file__).resolve().parent

RNG = np.random.default_rng(20121)
TABLE1 = {kk: float(v) for kk, v in SC.table1().items()}
P_PLANAR = [TABLE1[s] for s in SP.PLANAR_P]


@pytest.fixture(scope="module")
def manifest(root):
    return json.loads((root / "generated" / "manifest.json").read_text())


@pytest.fixture(scope="module")
def load(root):
    def _load(name: str) -> ca.Function:
        return ca.Function.load(str(root / "generated" / "casadi" / f"{name}.casadi"))
    return _load


def test_every_spec_has_a_file_matching_the_manifest(manifest, load):
    assert set(manifest["functions"]) == {s.name for s in SP.specs(paper())}
    for name, entry in manifest["functions"].items():
        fun = load(name)
        assert fun.name() == name
        assert [fun.name_in(i) for i in range(fun.n_in())] == [p["name"] for p in entry["inputs"]]
        assert [fun.name_out(i) for i in range(fun.n_out())] == [
            p["name"] for p in entry["outputs"]]
        for i, port in enumerate(entry["inputs"]):
            assert list(fun.size_in(i)) == port["shape"]
        assert fun.n_instructions() == entry["n_instructions"]


def test_operation_counts_do_not_grow(manifest):
    baseline = json.loads((HERE / "opcount_baseline.json").read_text())
    for name, entry in manifest["functions"].items():
        assert entry["n_instructions"] <= baseline["n_instructions"][name], (
            f"{name}: {entry['n_instructions']} instructions > baseline "
            f"{baseline['n_instructions'][name]} in tests/derive/codegen/opcount_baseline.json")


def _states(n: int, dim: int, angle_cols: tuple[int, ...]) -> np.ndarray:
    z = RNG.uniform(-2.0, 2.0, size=(n, dim))
    for c in angle_cols:
        z[:, c] = RNG.uniform(-1.4, 1.4, size=n)  # |angle| < pi/2
    return z


def _scale(*arrays: np.ndarray) -> np.ndarray:
    """Error model: double rounding relative to the largest term, not to the result."""
    return 1.0 + sum(np.abs(a) for a in arrays)


@pytest.mark.parametrize("full", [False, True], ids=["planar", "planar_full"])
def test_planar_dynamics_equal_sympy(load, full):
    mdl = planar.derive("xz")
    if not full:
        mdl = mdl.simplified(I=0, c=0, k=0)
    reps, z = linearize.plain_states((S.x, S.alpha))
    accs = [mdl.accelerations[v.diff(S.t, 2)].subs(reps) for v in (S.x, S.alpha)]
    params = (S.M, S.m, S.l, S.g, S.I, S.c, S.k) if full else (S.M, S.m, S.l, S.g)
    ref = sp.lambdify((z, S.F_x, params), accs, "numpy")
    n = 20000
    st = _states(n, 4, (1,))
    F = RNG.uniform(-20, 20, size=n)
    p = [*P_PLANAR, 0.003, 0.01, 0.05] if full else P_PLANAR
    fun = load("planar_dynamics_full" if full else "planar_dynamics").map(n)
    got = np.array(fun(st[:, :2].T, st[:, 2:].T, F[None, :], np.array(p)[:, None]))
    want = np.array(ref(st.T, F, p), dtype=float)
    assert np.all(np.abs(got - want) <= 1e-12 * _scale(want, F / p[0], st[:, 3] ** 2 * 10))


@pytest.mark.slow
def test_omip_dynamics_equal_sympy_solve(load):
    mdl = coupled.derive()
    reps, z = linearize.plain_states(mdl.q)
    params = (S.M, S.m, S.l, S.g, S.I, S.c, S.k)
    mass = sp.lambdify((z, params), mdl.mass_matrix.subs(reps), "numpy")
    forcing = sp.lambdify((z, (S.F_x, S.F_y), params), mdl.forcing.subs(reps), "numpy")
    fun = load("omip_dynamics")
    p = [*P_PLANAR, 0.003, 0.01, 0.05]
    for _ in range(300):
        st = _states(1, 8, (2, 3))[0]
        F = RNG.uniform(-20, 20, size=2)
        want = np.linalg.solve(np.array(mass(st, p), float),
                               np.array(forcing(st, F, p), float).ravel())
        got = np.array(fun(st[:4], st[4:], F, p)).ravel()
        assert np.allclose(got, want, rtol=1e-9, atol=1e-9)


def test_wheel_maps_are_inverse(load):
    wf, pf = load("wheel_forces"), load("platform_force")
    for F in RNG.uniform(-10, 10, size=(50, 3)):
        L = RNG.uniform(0.05, 1.0)
        f123 = np.array(wf(F, L)).ravel()
        assert np.allclose(np.array(pf(f123, L)).ravel(), F, atol=1e-12)
    alloc = np.array(wheels.derive().allocation, dtype=float)  # Eqs. 17-20, zero moment
    assert np.allclose(np.array(wf([0.0, 1.0, 0.0], 0.2)).ravel(), alloc[:, 1])


def test_backstepping_equals_sympy(load):
    exprs, state, ref = SP.backstepping_expressions()
    f_ref = sp.lambdify((state, ref, SP.CONTROL_P), exprs, "numpy")
    fun = load("backstepping")
    p = list(paper_port("backstepping"))
    for _ in range(300):
        s = [RNG.uniform(-1.4, 1.4), RNG.uniform(-3, 3), RNG.uniform(0.05, 1.0)]
        r = RNG.uniform(-0.5, 0.5, size=3)
        want = np.array(f_ref(s, r, p), dtype=float)
        got = np.array([float(v) for v in fun(s, r, p)])
        assert np.allclose(got, want, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", only(["linearization_planar", "linearization_3d"],
                                      ["linearization_planar"]))
@pytest.mark.parametrize("extra", [(0.0, 0.0, 0.0), (0.004, 0.01, 0.3)], ids=["paper", "full"])
def test_linearization_equals_sympy(load, name, extra):
    """The linearizations carry the rod's inertia and the frictions (I, c, k)."""
    lin = (linearize.planar_linearization("xz", paper_assumption=False)
           if name.endswith("planar") else linearize.coupled_linearization(False))
    values = {**TABLE1, **dict(zip((S.I, S.c, S.k), extra, strict=True))}
    A, B = load(name)([values[s] for s in SP.FULL_P])
    assert np.allclose(np.array(A), np.array(lin.A.subs(values), float), rtol=1e-14)
    assert np.allclose(np.array(B), np.array(lin.B.subs(values), float), rtol=1e-14)
    paper_lin = (linearize.planar_linearization("xz") if name.endswith("planar")
                 else linearize.coupled_linearization())
    if not any(extra):  # assumption 3: the paper's linearization
        assert np.allclose(np.array(A), np.array(paper_lin.A.subs(values), float), rtol=1e-14)


def test_sensor_angle_end_stops(load):
    f = load("sensor_angle")
    assert float(f(2.5, 0.0, 5.0)) == pytest.approx(0.0, abs=1e-15)
    assert float(f(5.0, 0.0, 5.0)) == pytest.approx(np.pi / 6)
    assert float(f(0.0, 0.0, 5.0)) == pytest.approx(-np.pi / 6)
