"""The heading loop: derived from I_z psi'' = N_z, its poles where the gains put them."""

from __future__ import annotations

import sympy as sp

from derive.control import yaw
from derive.model import platform
from derive.model import symbols as S
from derive.model.robot import paper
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
