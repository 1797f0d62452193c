"""The robot's own self-consistency: its wheel maps and its heading loop, checked exactly.

The paper's printed equations are always checked against the paper's geometry
(:mod:`derive.verify.checks`); these checks are about the robot being generated for
(:mod:`derive.model.robot`): whatever its wheel layout, the allocation must reproduce every
commanded force and yaw moment exactly, and be the least-norm one.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from derive.control import backstepping as BS
from derive.control import lqr, yaw
from derive.model import motor, platform
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model.robot import Robot
from derive.symbolic.exact_zero import zero_check
from derive.verify.consistency import Consistency, all_zero


def allocation_exact(robot: Robot) -> Consistency:
    """Balance times allocation is the identity: every ``(F_x, F_y, N_z)`` reproduced.

    Parameters
    ----------
    robot : Robot
        The robot.

    Returns
    -------
    Consistency
        Decided by the project's zero test on ``B A - I``.
    """
    lay = robot.layout()
    if lay.generic is not None:
        g = lay.generic  # B A - I = (G adj - det I) / det
        return all_zero(f"{lay.count} wheels reproduce any (F_x, F_y, N_z) exactly",
                        list(_cayley(g)), "B B^T adj - det I, the sines and cosines as symbols")
    fx, fy, nz = sp.symbols("F_x F_y N_z", real=True)
    net = lay.platform_force(lay.wheel_forces(fx, fy, nz))
    diff = [net[0] - fx, net[1] - fy, net[2] - nz]
    return all_zero(f"{lay.count} wheels reproduce any (F_x, F_y, N_z) exactly", diff,
                     "net force and moment of the allocated wheel forces minus the command")


def allocation_least_norm(robot: Robot) -> Consistency:
    """The allocation lies in the row space of the balance: the least-norm solution.

    Parameters
    ----------
    robot : Robot
        The robot.

    Returns
    -------
    Consistency
        ``(I - B^T (B B^T)^-1 B) A = 0``: no part of the wheel forces lies in the null space
        of the balance (which would change no wrench and only add force).
    """
    lay = robot.layout()
    if lay.generic is not None:
        g = lay.generic  # (I - B^T adj B / det) A det^2 = B^T adj (det I - G adj)
        residual = g.balance.T * g.adjugate * -_cayley(g)
        return all_zero(f"{lay.count}-wheel allocation is the least-norm one",
                        list(residual.applyfunc(sp.expand)), "component of the allocation in "
                        "the balance's null space times det^2, the sines and cosines as symbols")
    B, A = lay.balance, lay.allocation
    gram = B * B.T
    proj = sp.eye(lay.count) - B.T * gram.adjugate() * B / gram.det()
    return all_zero(f"{lay.count}-wheel allocation is the least-norm one", list(proj * A),
                     "component of the allocation in the balance's null space")


def _cayley(g) -> sp.Matrix:
    """``G adj(G) - det(G) I`` expanded (zero: the adjugate's defining identity)."""
    gram = g.balance * g.balance.T
    return (gram * g.adjugate - g.det * sp.eye(3)).applyfunc(sp.expand)


def heading_loop(robot: Robot) -> Consistency:
    """The heading law's closed loop is ``s^2 + 2 zeta w s + w^2`` and stable at its gains.

    Parameters
    ----------
    robot : Robot
        The robot (its ``yaw_wn``, ``yaw_zeta``).

    Returns
    -------
    Consistency
        The characteristic polynomial compared exactly, and its roots at the robot's gains.
    """
    law = yaw.derive()
    s = sp.Symbol("s")
    want = s**2 + 2 * S.yaw_zeta * S.yaw_wn * s + S.yaw_wn**2
    same = sp.expand(law.characteristic - want) == 0
    gains = {S.yaw_wn: robot.value("control.yaw_wn"), S.yaw_zeta: robot.value("control.yaw_zeta")}
    # exact roots (a quadratic): a critically damped loop's double root stalls nroots
    roots = sp.roots(sp.Poly(law.characteristic.subs(gains), s), multiple=True)
    stable = len(roots) == 2 and all(bool(sp.re(r) < 0) for r in roots)
    return Consistency("heading loop: I_z psi'' = N_z closed by the law has poles at "
                       "yaw_wn, damping yaw_zeta", same and stable,
                       f"characteristic {sp.sstr(law.characteristic)}; poles at the robot's "
                       f"gains {', '.join(sp.sstr(sp.N(r, 4)) for r in roots)}")


def backstepping_loop(robot: Robot) -> Consistency:
    """The known-l error dynamics are stable at the robot's own gains ``K1, K2``.

    Parameters
    ----------
    robot : Robot
        The robot (its ``K1``, ``K2``).

    Returns
    -------
    Consistency
        The eigenvalues of ``(x_e, e_b)' = A (x_e, e_b)`` at the robot's gains, exactly.
    """
    gains = {S.K1: robot.value("control.K1"), S.K2: robot.value("control.K2")}
    eig = [sp.nsimplify(sp.simplify(e.subs(gains))) for e in BS.error_eigenvalues()]
    stable = all(bool(sp.re(e) < 0) for e in eig)
    return Consistency(f"backstepping error dynamics stable at the robot's gains (K1 = "
                       f"{sp.sstr(gains[S.K1])}, K2 = {sp.sstr(gains[S.K2])})", stable,
                       f"eigenvalues {', '.join(sp.sstr(e) for e in eig)}")


def lqr_design(robot: Robot) -> Consistency:
    """The generated LQR stabilizes the robot's linearization, and fits the firmware's range.

    Checked exactly, apart from the design's own eigenvalues: the characteristic polynomial of
    ``A - B K`` with the generated gain taken as the exact rationals of its doubles, and
    Routh-Hurwitz's conditions on it.

    Parameters
    ----------
    robot : Robot
        The robot (its M, m, l, g, I, c, k).

    Returns
    -------
    Consistency
        Whether the four conditions hold and every gain lies in its ``omip_params`` range.
    """
    A, B = lqr.plant(robot)
    gain = lqr.design(robot).gain
    K = sp.Matrix([[sp.Rational(g) for g in gain]])
    s = sp.Symbol("s")
    closed = A - B * K
    a0, a1, a2, a3, a4 = sp.Poly(closed.charpoly(s).as_expr(), s).all_coeffs()
    conditions = [a0 > 0, a1 > 0, a2 > 0, a3 > 0, a4 > 0, a1 * a2 - a0 * a3 > 0,
                  a3 * (a1 * a2 - a0 * a3) - a1**2 * a4 > 0]
    hurwitz = all(bool(c) for c in conditions)
    ranges = [SC.RANGES[f"lqr_{n}"] for n in lqr.LQR_GAINS]
    inside = all(float(r.low) <= g <= float(r.high) for g, r in zip(gain, ranges, strict=True))
    return Consistency("the generated LQR stabilizes the linearization (Routh-Hurwitz, exact) "
                       "and fits omip_params' ranges", hurwitz and inside,
                       "gain " + ", ".join(f"{n} = {g:.6g}" for n, g in
                                           zip(lqr.LQR_GAINS, gain, strict=True))
                       + ("" if inside else f"; beyond {ranges[0].text()}: the robot is too "
                          "stiff for the firmware's LQR (its rod's l, M, m or the joint "
                          "friction c)"))


def rotation_orthogonal(robot: Robot) -> Consistency:
    """The body-to-world rotation and the controller's world-to-body map are inverses.

    Parameters
    ----------
    robot : Robot
        The robot (unused: the maps do not depend on it).

    Returns
    -------
    Consistency
        ``R(psi) R(psi)^T F - F`` decided zero.
    """
    del robot
    law = yaw.derive()
    psi = law.state[0]
    back = platform.rotation(psi) * law.body_force - sp.Matrix([S.F_x, S.F_y])
    return all_zero("world-to-body then body-to-world gives back the force", list(back),
                     "difference")


def motor_energy_balance(robot: Robot) -> Consistency:
    """The motor's powers balance and the gearbox never creates power, for every wheel's motor.

    Parameters
    ----------
    robot : Robot
        The robot (the chain is the same for every motor).

    Returns
    -------
    Consistency
        ``v i - (tau_m w_m + R_a i^2)`` decided zero (electrical power = mechanical power +
        copper loss); the gearbox's loss ``tau_m w_m - f s`` decided non-negative in each of
        the eight regions of ``f``'s sign and the rim speed (beyond the band either way,
        within it either side of zero), for any efficiency in ``(0, 1)``; and ``g`` decided
        ``1/eta`` driving and ``eta`` braking beyond the band.
    """
    del robot
    mc = motor.chain()
    balance = all_zero("DC motor: electrical power = mechanical power + copper loss",
                       [mc.voltage * mc.current - (mc.motor_torque * mc.motor_speed
                                                   + S.R_a * mc.current**2)],
                       "v i - tau_m w_m - R_a i^2")
    if not balance.ok:
        return balance
    bad = _gear_loss_negative(mc)
    name = ("DC motor: electrical power = mechanical power + copper loss; the gearbox loses "
            "power driving and braking")
    if bad:
        return Consistency(name, False, bad)
    return Consistency(name, True, f"{balance.detail}; tau_m w_m - f s >= 0 in every region "
                       "(positive coefficients), g = 1/eta driving and eta braking: exact")


def _gear_loss_negative(mc: motor.MotorChain) -> str:
    """Where the gearbox's loss is not shown non-negative, or ``g`` is wrong ('' if nowhere).

    In each region the clamp ``c`` is its value there (1, -1 or ``s / GEAR_BAND``), ``f`` is
    ``+-P`` and ``s`` a positive symbol's image in the region, ``eta = 1 / (1 + H)``, all of
    ``P, Q, H`` positive: the loss is then a rational function whose numerator and denominator
    have only positive coefficients (a sufficient condition, so "not shown" is not "false").
    """
    P, Q, H = sp.symbols("P Q H", positive=True)
    band = motor.GEAR_BAND
    c = motor.gear_regime(mc.speed)
    eta = 1 / (1 + H)
    regions = {"s > band": (band + Q, 1), "0 < s < band": (band * Q / (1 + Q), None),
               "-band < s < 0": (-band * Q / (1 + Q), None), "s < -band": (-band - Q, -1)}
    for f_sign in (1, -1):
        for where, (speed, clamp) in regions.items():
            value = speed / band if clamp is None else sp.Integer(clamp)
            loss = mc.gear_loss.subs(c, value).subs({mc.force: f_sign * P, mc.speed: speed,
                                                     S.eta: eta})
            num, den = sp.fraction(sp.factor(sp.together(loss)))
            for part in (num, den):
                poly = sp.Poly(sp.expand(part), P, Q, H)
                if any(k < 0 for k in poly.coeffs()):
                    sign = ">" if f_sign > 0 else "<"
                    return (f"the gearbox's loss is not shown >= 0 for f {sign} 0, {where}: "
                            f"{sp.factor(loss)}")
            if clamp is not None:  # beyond the band: the textbook factors
                g = (mc.motor_torque * S.N_g / (S.r_w * mc.force)).subs(c, value).subs(
                    {mc.force: f_sign * P, mc.speed: speed})
                want = 1 / S.eta if f_sign * clamp > 0 else S.eta
                if not zero_check(g - want).zero:
                    return f"g = {sp.simplify(g)} for f {'>' if f_sign > 0 else '<'} 0, {where}"
    return ""


def wheel_virtual_work(robot: Robot) -> Consistency:
    """The wheels' power is the platform's: ``sum f_i s_i = F_b . v_b + N_z psi'``.

    Parameters
    ----------
    robot : Robot
        The robot (its wheels).

    Returns
    -------
    Consistency
        The rim speeds from the kinematics against the balance: decided zero for any wheel
        forces and any twist.
    """
    lay = robot.layout()  # the kinematics need the angles themselves
    forces = sp.Matrix(sp.symbols(f"f1:{lay.count + 1}", real=True))
    vx, vy, w = sp.symbols("v_bx v_by psidot", real=True)
    speeds = motor.rim_speeds(lay, sp.Matrix([vx, vy]), w)
    wrench = lay.platform_force(forces)
    diff = sp.expand((forces.T * speeds)[0] - (wrench[0] * vx + wrench[1] * vy + wrench[2] * w))
    # linear in the forces with no other term: zero for all forces iff each coefficient is
    # (one wheel's angle each: cheap to decide whatever the layout)
    parts = [diff.coeff(f) for f in forces]
    rest = sp.expand(diff - sum(p * f for p, f in zip(parts, forces, strict=True)))
    return all_zero(f"{lay.count} wheels: rim speeds from the kinematics do the platform's "
                     "work (sum f_i s_i = F_b . v_b + N_z psi')", [*parts, rest],
                     "difference, per wheel force")


CHECKS = (allocation_exact, allocation_least_norm, heading_loop, backstepping_loop,
          lqr_design, rotation_orthogonal, motor_energy_balance, wheel_virtual_work)


@cache
def run(robot: Robot) -> tuple[Consistency, ...]:
    """Every robot check, in order.

    Parameters
    ----------
    robot : Robot
        The robot generated for.

    Returns
    -------
    tuple of Consistency
        One result per check; a check that raises becomes a failed result naming it.
    """
    out = []
    for fn in CHECKS:
        try:
            out.append(fn(robot))
        except Exception as exc:  # a failed check, reported (the gate stops the generator)
            out.append(Consistency(f"{fn.__name__} errored", False,
                                   f"{type(exc).__name__}: {exc}"))
    return tuple(out)


def markdown(robot: Robot, checks: tuple[Consistency, ...]) -> str:
    """The robot's section of the verification report.

    Parameters
    ----------
    robot : Robot
        The robot generated for.
    checks : tuple of Consistency
        :func:`run`'s results.

    Returns
    -------
    str
        Markdown: the robot, its wheels, and one line per check.
    """
    lay = robot.layout()
    deg = ", ".join(sp.sstr(a) for a in robot.angles_deg)
    lines = [f"## The robot generated for: {robot.name}", "",
             robot.description or "(no description)", "",
             (f"{lay.count} omni-wheels at {deg} deg. The printed equations above are checked "
             "against the paper's own geometry whatever robot is generated; these checks are "
             "the robot's own."), ""]
    lines += [f"- [{'ok' if c.ok else 'FAILED'}] {c.name}: {c.detail}" for c in checks]
    return "\n".join(lines) + "\n"
