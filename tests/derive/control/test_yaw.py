"""The heading loop: derived from I_z psi'' = N_z, its poles where the gains put them."""

from __future__ import annotations

import tomllib

import pytest
import sympy as sp

from derive.control import yaw
from derive.model import platform
from derive.model import symbols as S
from derive.model.robot import PAPER_FILE, paper, parse
from derive.verify import robot_checks


def test_the_law_places_the_closed_loop_poles():
    law = yaw.derive()
    psi, psidot = law.state
    acc = platform.yaw_model().psi_ddot.subs(S.N_z, law.moment)
    want = -S.yaw_wn**2 * (psi - S.psi_r) - 2 * S.yaw_zeta * S.yaw_wn * psidot
    assert sp.expand(acc - want) == 0
    assert robot_checks.heading_loop(paper()).ok


def test_body_force_turns_the_world_force_by_minus_psi():
    law = yaw.derive()
    psi = law.state[0]
    at_quarter = law.body_force.subs(psi, sp.pi / 2)
    assert list(at_quarter) == [S.F_y, -S.F_x]  # world +y is body +x after a quarter turn
    assert robot_checks.rotation_orthogonal(paper()).ok


def test_platform_motion_is_eulers_equation():
    mdl = platform.yaw_model()
    assert sp.expand(mdl.psi_ddot * S.I_z - S.N_z) == 0
    assert list(mdl.world_force.subs(S.psi, 0)) == [S.F_bx, S.F_by]


@pytest.mark.parametrize(("wn", "zeta"), [(8, 1), (10, 1), (0.5, 0.05), (1000, 10), (3, 2)])
def test_the_robot_check_of_the_heading_loop_holds_at_any_gains(wn, zeta):
    """A critically damped loop's double pole once stalled the numeric root finder."""
    data = tomllib.loads(PAPER_FILE.read_text())
    data["control"].update(yaw_wn=wn, yaw_zeta=zeta)
    check = robot_checks.heading_loop(parse(data))
    assert check.ok, check.detail


@pytest.mark.parametrize(("k1", "k2", "eigenvalues"), [
    (5, 5, {-5 - sp.I, -5 + sp.I}),   # the paper's gains
    (4, 6, {-5}),                     # a double pole: (s + 5)^2 = s^2 + 10 s + 25
    (1, 9, {-5 + sp.sqrt(15), -5 - sp.sqrt(15)}),
])
def test_the_robot_check_of_the_backstepping_loop_is_at_the_robots_gains(k1, k2, eigenvalues):
    """Not at Table 1's K1 = K2 = 5: at the gains of the robot generated for."""
    data = tomllib.loads(PAPER_FILE.read_text())
    data["control"].update(K1=k1, K2=k2)
    check = robot_checks.backstepping_loop(parse(data))
    assert check.ok
    assert f"K1 = {k1}, K2 = {k2}" in check.name
    found = {sp.nsimplify(sp.sympify(e)) for e in check.detail.split("eigenvalues ")[1]
             .split(", ")}
    assert found == eigenvalues
