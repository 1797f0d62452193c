"""The backstepping design, its closed-loop Lyapunov identities, the platform drift, and the
linearization against python-control's numerical one (Table 1 of the paper)."""

from __future__ import annotations

import control
import numpy as np
import pytest
import sympy as sp

from derive.control import backstepping as BS
from derive.control import drift
from derive.control import feedback_linearization as FL
from derive.model import coupled, linearize, planar
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.symbolic.exact_zero import trig_reduce, zero_check
from tests.tiers import only


@pytest.mark.parametrize("name", ["V2", "V3"])
def test_lyapunov_identity_along_real_closed_loop(name):
    assert trig_reduce(BS.closed_loop_lyapunov()[name]).zero


def test_lyapunov_identity_fails_with_friction():
    """The identity is a property of the frictionless model: with c > 0 it breaks."""
    des = BS.derive()
    full = planar.derive("xz")
    sdd, add = S.x.diff(S.t, 2), S.alpha.diff(S.t, 2)
    acc = sp.solve([full.eq_platform, full.eq_rod], [sdd, add], dict=True)[0][add]
    fl = FL.derive()
    force = fl.force_law.subs(fl.u_sym, BS.in_state(des.u_known, des))
    dV = des.V2.diff(S.t).subs(add, acc.subs(S.F_x, force)).subs({S.I: 0, S.k: 0})
    res = dV + S.K1 * des.x_e**2 + S.K2 * des.e_b**2
    assert not zero_check(res).zero


def test_error_dynamics_closed_form():
    A = BS.derive().error_matrix
    assert sp.Matrix([[-S.K1, 1], [-1, -S.K2]]) == A
    s = sp.Symbol("s")
    assert sp.expand(A.charpoly(s).as_expr() - (s**2 + (S.K1 + S.K2) * s + S.K1 * S.K2 + 1)) == 0
    eig = sorted((complex(e.subs({S.K1: 5, S.K2: 5})) for e in BS.error_eigenvalues()),
                 key=lambda z: z.imag)
    assert np.allclose(eig, [-5 - 1j, -5 + 1j])


def test_update_law_is_free_of_l():
    des = BS.derive()
    assert S.l not in des.lhat_dot.free_symbols
    assert S.l not in des.bracket.free_symbols


def test_platform_drift_matches_first_order_prediction():
    run = drift.run(0.05, duration=20.0)
    assert abs(run.angle_end) < 1e-8
    assert run.velocity_end == pytest.approx(run.velocity_predicted, rel=2e-3)
    # the first-order prediction is exact in the limit; at 0.2 rad it is within 1 %
    big = drift.run(0.2)
    assert big.velocity_end == pytest.approx(big.velocity_predicted, rel=1e-2)
    assert big.position_end > 10.0


def _numeric_planar_system():
    mdl = planar.paper_model("xz")
    reps, z = linearize.plain_states((S.x, S.alpha))
    acc = [mdl.accelerations[v.diff(S.t, 2)].subs(reps) for v in (S.x, S.alpha)]
    tab = {kk: float(v) for kk, v in SC.table1().items()}
    f_num = sp.lambdify((z, S.F_x), [e.subs(tab) for e in [z[2], z[3], *acc]], "numpy")

    def updfcn(_t, x, u, _params):  # python-control signal order
        return np.array(f_num(x, u[0]), dtype=float)

    return control.nlsys(updfcn, None, states=4, inputs=1, outputs=4, name="planar")


def _numeric_coupled_system():
    mdl = coupled.derive().subs({S.I: 0, S.c: 0, S.k: 0})
    reps, z = linearize.plain_states(mdl.q)
    tab = {kk: float(v) for kk, v in SC.table1().items()}
    mass = sp.lambdify((z,), mdl.mass_matrix.subs(reps).subs(tab), "numpy")
    forcing = sp.lambdify((z, (S.F_x, S.F_y)), mdl.forcing.subs(reps).subs(tab), "numpy")

    def updfcn(_t, x, u, _params):  # python-control signal order
        qdd = np.linalg.solve(np.array(mass(x), float), np.array(forcing(x, u), float).ravel())
        return np.concatenate([x[4:], qdd])

    return control.nlsys(updfcn, None, states=8, inputs=2, outputs=8, name="omip")


@pytest.mark.parametrize("which", only(["planar", "3d"], ["planar"]))
def test_linearization_matches_python_control(which):
    if which == "planar":
        sys_nl, lin = _numeric_planar_system(), linearize.planar_linearization("xz")
    else:
        sys_nl, lin = _numeric_coupled_system(), linearize.coupled_linearization()
    n, m = lin.A.shape[0], lin.B.shape[1]
    lin_num = control.linearize(sys_nl, np.zeros(n), np.zeros(m), eps=1e-6)
    tab = SC.table1()
    A = np.array(lin.A.subs(tab), dtype=float)
    B = np.array(lin.B.subs(tab), dtype=float)
    # python-control uses one-sided differences: error ~ eps * second derivative
    assert np.allclose(lin_num.A, A, atol=1e-4)
    assert np.allclose(lin_num.B, B, atol=1e-4)
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == n
