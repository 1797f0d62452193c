"""Every symbol of the derivation, with an English description and a unit.

This module is the single source of truth for names and state orderings: the generator
copies :data:`STATE_ORDER` and the descriptions into ``generated/manifest.json``, and the
runtime reads them from there.

Notation follows Viet et al. 2012: ``x, y`` platform position, ``alpha, beta`` projection
angles of the rod on the x-z and y-z planes, measured from the upward z axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

t = dynamicsymbols._t  # the time symbol sympy.physics.mechanics differentiates by


@dataclass(frozen=True)
class SymbolInfo:
    """Description of one symbol: what it is, its unit."""

    name: str
    description: str
    unit: str


def _param(name: str, description: str, unit: str, **assumptions: bool) -> sp.Symbol:
    sym = sp.Symbol(name, real=True, **assumptions)
    DESCRIPTIONS[sym] = SymbolInfo(name, description, unit)
    return sym


DESCRIPTIONS: dict[sp.Basic, SymbolInfo] = {}

# Parameters (Table 1 of the paper gives M, m, l, L, g, lambda, K1, K2).
M = _param("M", "mass of the omnidirectional platform (OMP)", "kg", positive=True)
m = _param("m", "mass of the rod", "kg", positive=True)
l = _param("l", "distance from the rotary point O to the rod's centre of gravity", "m",
           positive=True)
g = _param("g", "gravitational acceleration", "m/s^2", positive=True)
I = _param("I", "moment of inertia of the rod about a transverse axis through its COG",
           "kg m^2", nonnegative=True)
c = _param("c", "viscous friction of the universal joint, per projection angle (c_x = c_y): "
           "a couple -c alpha' (-c beta') on the rod about the joint, against its rate",
           "N m s/rad", nonnegative=True)
k = _param("k", "viscous friction of the platform, per axis (k_x = k_y): a force -k x' "
           "(-k y') on the platform, against its velocity", "N s/m", nonnegative=True)
L = _param("L", "distance from a wheel's contact centre to the platform centre O", "m",
           positive=True)
K1 = _param("K1", "backstepping gain of the tracking error x_e", "1/s", positive=True)
K2 = _param("K2", "backstepping gain of the backstepping error e_b", "1/s", positive=True)
lam = _param("lambda", "adaptation gain of the estimate l^", "m^2 s/rad^2", positive=True)
I_z = _param("I_z", "moment of inertia of the platform about the vertical axis through O",
             "kg m^2", positive=True)
yaw_wn = _param("yaw_wn", "natural frequency of the heading loop", "rad/s", positive=True)
yaw_zeta = _param("yaw_zeta", "damping ratio of the heading loop", "", positive=True)
r_w = _param("r_w", "omni-wheel radius", "m", positive=True)
N_g = _param("N_g", "gear ratio: motor turns per wheel turn", "", positive=True)
eta = _param("eta", "gearbox efficiency: the share of the power through the gearbox that it "
             "passes on, driving and braking (derive.model.motor)", "",
             positive=True)
K_t = _param("K_t", "motor torque constant, equal to its back-EMF constant in SI units",
             "N m/A", positive=True)
R_a = _param("R_a", "motor winding resistance", "ohm", positive=True)
V_s = _param("V_s", "supply voltage of the motor drivers", "V", positive=True)
span = _param("Theta", "angle spanned by the potentiometer between V_min and V_max", "rad",
              positive=True)

# Inputs and reactions.
F_x = _param("F_x", "horizontal control force on the platform, x direction", "N")
F_y = _param("F_y", "horizontal control force on the platform, y direction", "N")
H_x = _param("H_x", "horizontal reaction force of the joint on the rod, x direction", "N")
V_r = _param("V", "vertical reaction force of the joint on the rod", "N")
F1, F2, F3 = (
    _param(f"F{i}", f"drive force of omni-wheel {i}, positive counter-clockwise about z", "N")
    for i in (1, 2, 3)
)
N_z = _param("N_z", "yaw moment of the wheel forces about the vertical axis through O",
             "N m")
F_bx = _param("F_bx", "net wheel force along the platform's own x axis (body frame)", "N")
F_by = _param("F_by", "net wheel force along the platform's own y axis (body frame)", "N")
psi_r = _param("psi_r", "reference heading", "rad")
V_pot = _param("V_x", "potentiometer voltage", "V")
V_min = _param("V_min", "potentiometer voltage at one end of its travel", "V")
V_max = _param("V_max", "potentiometer voltage at the other end of its travel", "V")

PARAMETERS = frozenset({M, m, l, g, I, c, k, L, K1, K2, lam, span, V_min, V_max, I_z, yaw_wn,
                        yaw_zeta, r_w, N_g, eta, K_t, R_a, V_s})
"""The model's constants: a verdict may scale an equation by a function of these only.

Everything else in an equation (coordinates, rates, accelerations, forces, reactions,
inputs, wheel forces, voltages, controller signals) is an unknown: two equations are the
same only when they agree for every value of their unknowns.
"""

# Generalized coordinates (functions of time).
x, y, alpha, beta = dynamicsymbols("x y alpha beta", real=True)
for _s, _d, _u in (
    (x, "platform displacement along x", "m"),
    (y, "platform displacement along y", "m"),
    (alpha, "projection angle of the rod on the x-z plane, from +z towards +x", "rad"),
    (beta, "projection angle of the rod on the y-z plane, from +z towards +y", "rad"),
):
    DESCRIPTIONS[_s] = SymbolInfo(str(_s.func), _d, _u)

psi = dynamicsymbols("psi", real=True)
DESCRIPTIONS[psi] = SymbolInfo("psi", "heading of the platform: angle from the world x axis "
                               "to the platform's x axis, counter-clockwise", "rad")

# Controller quantities (functions of time).
x_r = dynamicsymbols("x_r", real=True)  # reference angle
l_hat = dynamicsymbols("lhat", real=True)  # estimate of l
DESCRIPTIONS[x_r] = SymbolInfo("x_r", "reference of the projection angle", "rad")
DESCRIPTIONS[l_hat] = SymbolInfo("lhat", "adaptive estimate of l", "m")

# State orderings: the one place they are defined.
STATE_ORDER: dict[str, tuple[str, ...]] = {
    "planar": ("x", "alpha", "xdot", "alphadot"),
    "omip": ("x", "y", "alpha", "beta", "xdot", "ydot", "alphadot", "betadot"),
    # the runtime's closed loop: the 3-D state, the two adaptive estimates, then the
    # outer loop's reference filter (alpha_r, alpha_r', beta_r, beta_r'); zero without it
    "closed_loop": ("x", "y", "alpha", "beta", "xdot", "ydot", "alphadot", "betadot",
                    "lhat_x", "lhat_y", "ref_x", "refdot_x", "ref_y", "refdot_y",
                    "psi", "psidot"),
    # the closed loop's controller states (the estimates and the reference filter)
    "controller": ("lhat_x", "lhat_y", "ref_x", "refdot_x", "ref_y", "refdot_y"),
}
OMIP_Q = (x, y, alpha, beta)


def wheel_force(i: int) -> sp.Symbol:
    """The drive force of omni-wheel ``i`` (1-based): ``F1, F2, F3`` above, ``F4 ...`` alike."""
    return sp.Symbol(f"F{i}", real=True)


def describe(sym: sp.Basic) -> SymbolInfo:
    """Return the description of ``sym`` (raises ``KeyError`` for an unknown symbol)."""
    return DESCRIPTIONS[sym]


def replace(expr: sp.Basic, reps: dict) -> sp.Basic:
    """``expr.subs(reps)``, by the much cheaper ``xreplace`` when that is the same.

    ``xreplace`` matches subtrees literally. For maps like ``linearize.plain_states`` (functions
    of time and their derivatives to symbols) or parameters to values, it agrees with
    ``subs`` when every key is a plain symbol other than ``t`` (parameters), or when every
    derivative in ``expr`` is itself a key: otherwise it would replace ``alpha(t)`` inside
    ``alpha''(t)`` and the derivative of a symbol would vanish.
    """
    if (all(isinstance(k, sp.Symbol) and k != t for k in reps)
            or all(d in reps for d in expr.atoms(sp.Derivative))):
        return expr.xreplace(reps)
    return expr.subs(reps)
