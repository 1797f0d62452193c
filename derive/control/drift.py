"""What the Lyapunov proof does not cover: the platform, simulated under the paper's loop.

The known-l backstepping loop of one plane is integrated from the derived plant (Eqs. 12-13
under assumption (3), force of Eq. 29 with u of Eq. 40), for the paper's Table 1 values and
Table 2 initial angles. Numbers are rounded so that the report's bytes are reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp
from scipy.integrate import solve_ivp

from derive.control import backstepping as BS
from derive.control import feedback_linearization as FL
from derive.model import planar
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model.linearize import plain_states


@dataclass(frozen=True)
class DriftRun:
    """Platform state at the end of a closed-loop run of one plane."""

    angle0: float
    duration: float
    angle_end: float
    velocity_end: float
    position_end: float
    velocity_predicted: float


@cache
def _rhs():
    des = BS.derive()
    fl = FL.derive()
    mdl = planar.paper_model("xz")
    u = BS.in_state(des.u_known, des).subs(S.x_r, 0).doit()
    force = fl.force_law.subs(fl.u_sym, u)
    reps, z = plain_states((S.x, S.alpha))
    accs = [mdl.accelerations[v.diff(S.t, 2)].subs(S.F_x, force) for v in (S.x, S.alpha)]
    accs = [sp.simplify(a.subs(reps)) for a in accs]
    params = (S.M, S.m, S.l, S.g, S.K1, S.K2)
    f = sp.lambdify((z, params), [z[2], z[3], *accs], "numpy")
    return f, params


def run(angle0: float, duration: float = 20.0) -> DriftRun:
    """Integrate one plane from ``angle0`` (rest, platform at 0) for ``duration`` seconds."""
    f, params = _rhs()
    tab = SC.table1()
    p = tuple(float(tab[s]) for s in params)
    sol = solve_ivp(lambda _t, z: f(z, p), (0.0, duration), [0.0, angle0, 0.0, 0.0],
                    method="DOP853", rtol=1e-11, atol=1e-12)
    drift = BS.platform_drift()
    pred = drift["delta_velocity"].subs({drift["alpha_0"]: angle0, drift["alphadot_0"]: 0})
    pred = float(pred.subs(tab))
    x, a, xd, _ = sol.y[:, -1]
    return DriftRun(angle0=angle0, duration=duration, angle_end=float(a),
                    velocity_end=float(xd), position_end=float(x), velocity_predicted=pred)


def runs() -> dict[str, DriftRun]:
    """The paper's two planes: alpha0 = 0.2 rad (x-z), beta0 = 0.1 rad (y-z)."""
    return {"x-z (alpha0 = 0.2 rad)": run(0.2), "y-z (beta0 = 0.1 rad)": run(0.1)}

