"""Second, independent route to the planar model: Kane's method (sympy.physics.mechanics).

No free-body diagram and no reaction forces: the platform is a particle on a line, the rod a
rigid body pinned to it; the joint friction is a couple between the two bodies.
"""

from __future__ import annotations

from sympy.physics.mechanics import (
    KanesMethod,
    Particle,
    Point,
    ReferenceFrame,
    RigidBody,
    dynamicsymbols,
    inertia,
)

from derive.model import symbols as S


def derive_accelerations(plane: str = "xz") -> dict:
    """Accelerations ``{s'': ..., angle'': ...}`` of the plane from Kane's equations."""
    if plane == "xz":
        s, ang, F, axis = S.x, S.alpha, S.F_x, 1
    elif plane == "yz":
        s, ang, F, axis = S.y, S.beta, S.F_y, 0
    else:
        raise ValueError(f"plane must be 'xz' or 'yz', got {plane!r}")
    u_s, u_a = dynamicsymbols(f"u_{s.func} u_{ang.func}", real=True)
    N = ReferenceFrame("N")
    A = ReferenceFrame("A")
    h = N.x if plane == "xz" else N.y
    # xz: rotation about +N.y takes N.z towards N.x; yz: rotation about -N.x takes N.z to N.y
    n_axis = N.y if axis == 1 else -N.x
    A.orient_axis(N, n_axis, ang)
    A.set_ang_vel(N, u_a * n_axis)

    O0 = Point("O0")
    O0.set_vel(N, 0)
    P = O0.locatenew("P", s * h)
    P.set_vel(N, u_s * h)
    G = P.locatenew("G", S.l * A.z)
    G.v2pt_theory(P, N, A)

    cart = Particle("cart", P, S.M)
    inert = inertia(A, S.I, S.I, 0)
    rod_body = RigidBody("rod", G, A, S.m, (inert, G))
    loads = [
        (P, (F - S.k * u_s) * h),
        (G, -S.m * S.g * N.z),
        (A, -S.c * u_a * n_axis),
    ]
    kane = KanesMethod(N, q_ind=[s, ang], u_ind=[u_s, u_a],
                       kd_eqs=[s.diff(S.t) - u_s, ang.diff(S.t) - u_a])
    kane.kanes_equations([cart, rod_body], loads)
    udot = kane.mass_matrix.LUsolve(kane.forcing)
    back = {u_s: s.diff(S.t), u_a: ang.diff(S.t)}
    # unsimplified: the comparison with Newton-Euler is decided by exact_zero.is_zero
    return {s.diff(S.t, 2): udot[0].subs(back), ang.diff(S.t, 2): udot[1].subs(back)}
