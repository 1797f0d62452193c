"""Planar cart-pendulum by Newton-Euler: rod and platform free-body diagrams combined.

One plane at a time (the paper's decoupling): ``plane="xz"`` uses ``(x, alpha, F_x)``,
``plane="yz"`` uses ``(y, beta, F_y)``. The rod stays in the plane, so ``l_xz = l``
exactly here. State ordering: see ``derive.model.symbols.STATE_ORDER["planar"]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from derive.model import platform, rod
from derive.model import symbols as S
from derive.symbolic.tidy import trig_cancel

_PLANES = {
    # plane: (platform coordinate, angle, force, horizontal unit vector, horizontal reaction)
    "xz": (S.x, S.alpha, S.F_x, sp.Matrix([1, 0, 0]), S.H_x),
    "yz": (S.y, S.beta, S.F_y, sp.Matrix([0, 1, 0]), sp.Symbol("H_y", real=True)),
}


@dataclass(frozen=True)
class PlanarModel:
    """Newton-Euler model of one plane.

    Attributes
    ----------
    s, angle, force : sympy.Expr
        Platform coordinate, projection angle and control force of the plane.
    G : sympy.Matrix
        Position of the rod's COG.
    rod_newton_h, rod_newton_v, rod_moment, platform_newton : sympy.Expr
        The four free-body equations (residuals, zero on solutions) with the reactions
        ``H`` and ``V`` still unknown.
    reactions : dict
        ``H`` and ``V`` solved from the rod's Newton equations.
    eq_platform, eq_rod : sympy.Expr
        The platform and moment equations with the reactions eliminated (Eqs. 10, 11 form).
    accelerations : dict
        ``s''`` and ``angle''`` solved from ``eq_platform`` and ``eq_rod``.
    """

    s: sp.Expr
    angle: sp.Expr
    force: sp.Expr
    G: sp.Matrix
    rod_newton_h: sp.Expr
    rod_newton_v: sp.Expr
    rod_moment: sp.Expr
    platform_newton: sp.Expr
    reactions: dict
    eq_platform: sp.Expr
    eq_rod: sp.Expr
    accelerations: dict

    def simplified(self, **values: sp.Expr) -> PlanarModel:
        """The model with parameters replaced, e.g. ``simplified(I=0, c=0, k=0)``."""
        reps = {getattr(S, name): v for name, v in values.items()}
        return PlanarModel(
            s=self.s, angle=self.angle, force=self.force, G=self.G,
            rod_newton_h=self.rod_newton_h.subs(reps), rod_newton_v=self.rod_newton_v.subs(reps),
            rod_moment=self.rod_moment.subs(reps), platform_newton=self.platform_newton.subs(reps),
            reactions={kk: v.subs(reps) for kk, v in self.reactions.items()},
            eq_platform=self.eq_platform.subs(reps), eq_rod=self.eq_rod.subs(reps),
            accelerations={kk: trig_cancel(v.xreplace(reps))
                           for kk, v in self.accelerations.items()},
        )


@cache  # pure and costly; every check and generator shares one derivation per plane
def derive(plane: str = "xz") -> PlanarModel:
    """Derive the planar model of ``plane`` ("xz" or "yz") with I, c, k symbolic."""
    if plane not in _PLANES:
        raise ValueError(f"plane must be one of {sorted(_PLANES)}, got {plane!r}")
    s, ang, F, e_h, H = _PLANES[plane]
    e_n = rod.E_Z.cross(e_h)  # rotation from +z towards e_h is positive about e_n
    O = s * e_h
    G = O + S.l * (sp.sin(ang) * e_h + sp.cos(ang) * rod.E_Z)
    R = H * e_h + S.V_r * rod.E_Z

    newton = rod.newton_residual(G, R)
    rod_h = (e_h.T * newton)[0]
    rod_v = newton[2]
    moment = rod.planar_moment_residual(G, O, R, e_n, ang)
    plat = platform.newton_residual(s, F, H)

    # linear in H and V: one solution (unpacking says so, and fails on any other count)
    (reactions,) = sp.solve([rod_h, rod_v], [H, S.V_r], dict=True)
    eq_platform = sp.expand(plat.subs(reactions))
    eq_rod = sp.expand(sp.trigsimp(sp.expand(moment.subs(reactions))))

    sdd, add = s.diff(S.t, 2), ang.diff(S.t, 2)
    sol = sp.solve([eq_platform, eq_rod], [sdd, add], dict=True)[0]
    acc = {sdd: trig_cancel(sol[sdd]), add: trig_cancel(sol[add])}
    return PlanarModel(s=s, angle=ang, force=F, G=G, rod_newton_h=rod_h, rod_newton_v=rod_v,
                       rod_moment=moment, platform_newton=plat, reactions=reactions,
                       eq_platform=eq_platform, eq_rod=eq_rod, accelerations=acc)


@cache
def paper_model(plane: str = "xz") -> PlanarModel:
    """The model of ``plane`` under the paper's assumption (3): ``I = c = k = 0``."""
    return derive(plane).simplified(I=0, c=0, k=0)
