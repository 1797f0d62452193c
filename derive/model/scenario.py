"""The paper's scenario (Tables 1-2) and this project's documented choices.

One source for the numbers the generated simulator, the manifest and the runtime use. The
paper's values are data; what the paper leaves open (``l^(0)``, the controller's envelope
limits) is marked as a choice so the reports can say so.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import sympy as sp

from derive.model import symbols as S

_R = sp.Rational
TABLE1 = {S.M: _R(1, 2), S.m: _R(1, 10), S.l: _R(3, 10), S.L: _R(1, 5), S.g: _R(981, 100),
          S.lam: 2, S.K1: 5, S.K2: 5}
"""Table 1 of the paper as exact rationals, in the order the manifest lists them."""

TABLE1_ORDER = tuple(TABLE1)
"""Table 1's symbols in the order the manifest lists them."""


def table1() -> dict[sp.Symbol, sp.Rational]:
    """Table 1 of the paper as exact rationals (a fresh copy of :data:`TABLE1`).

    Returns
    -------
    dict
        ``{M, m, l, L, g, lambda, K1, K2}`` to their values.
    """
    return dict(TABLE1)

TABLE2 = {"alpha0": "0.2", "beta0": "0.1", "x0": "0", "y0": "0", "alpha_r": "0",
          "beta_r": "0"}
"""Table 2: initial values and references (rad, m)."""

CHOICES = {
    "lhat0": ("0.5", "m", "initial estimate l^(0); not given by the paper"),
    "duration": ("20", "s", "simulated time of Figs. 11-16"),
    "l_min": ("0.05", "m", "lower bound of the l^ projection"),
    "l_max": ("2.0", "m", "upper bound of the l^ projection"),
    "angle_limit": ("1.2", "rad", "envelope guard on |alpha|, |beta| (below pi/2)"),
}
"""Values the paper does not give: (value, unit, meaning)."""


@dataclass(frozen=True)
class Range:
    """The allowed interval of one input: ``low`` may name another input (``l_min``)."""

    low: str
    high: str
    low_closed: bool
    high_closed: bool
    unit: str

    def text(self) -> str:
        """The interval as written in messages and the C header, e.g. ``(0, 1000]``."""
        return (f"{'[' if self.low_closed else '('}{self.low}, {self.high}"
                f"{']' if self.high_closed else ')'}")


def _r(low: str, high: str, unit: str, closed: str = "(]") -> Range:
    return Range(low, high, closed[0] == "[", closed[1] == "]", unit)


RANGES = {
    # physical ranges: wide enough for any table-top to room-sized robot, narrow enough that
    # the controller's arithmetic stays far from overflow in single precision (the header
    # and the runtime check the same intervals)
    # the masses, the rod's length and gravity start above zero: a subnormal one (M = 5e-324,
    # g = 1e-300) leaves no stabilizing LQR and overflows the fixed point's formats, and no
    # robot is lighter than a gram, shorter than a millimetre, or under 0.1 m/s^2 of gravity
    "M": _r("0.001", "1000", "kg", "[]"), "m": _r("0.001", "1000", "kg", "[]"),
    "l": _r("0.001", "10", "m", "[]"),
    "L": _r("0", "10", "m"), "g": _r("0.1", "100", "m/s^2", "[]"),
    "lambda": _r("0", "10000", "m^2 s/rad^2"), "K1": _r("0", "10000", "1/s"),
    "K2": _r("0", "10000", "1/s"),
    "l_min": _r("0", "10", "m"), "l_max": _r("l_min", "10", "m", "[]"),
    # cos(1.5) = 0.07: the force law divides by cos(angle)
    "angle_limit": _r("0", "1.5", "rad"), "force_max": _r("0", "10000", "N"),
    "I": _r("0", "100", "kg m^2", "[]"), "c": _r("0", "10000", "N m s/rad", "[]"),
    "k": _r("0", "10000", "N s/m", "[]"),
    "alpha0": _r("-1.5", "1.5", "rad", "[]"), "beta0": _r("-1.5", "1.5", "rad", "[]"),
    "lhat0": _r("0", "10", "m"),
    "duration": _r("0.01", "3600", "s", "[]"),
    "runs": _r("10", "100000", "", "[]"), "seed": _r("0", "4294967295", "", "[]"),
    # the robot description (robots/*.toml): yaw, wheels, motors, sensor
    "I_z": _r("0", "100", "kg m^2"), "r_w": _r("0", "1", "m"),
    "yaw_wn": _r("0", "1000", "rad/s"), "yaw_zeta": _r("0", "10", ""),
    "N_g": _r("1", "1000", "", "[]"), "eta": _r("0", "1", ""),
    "K_t": _r("0", "10", "N m/A"), "R_a": _r("0", "1000", "ohm"),
    "V_s": _r("0", "1000", "V"), "travel_deg": _r("0", "360", "deg"),
    "wheel_angle_deg": _r("-360", "360", "deg", "[]"), "wheel_count": _r("3", "12", "", "[]"),
    "wheel_gain": _r("0", "2", "", "(]"), "psi0": _r("-3.15", "3.15", "rad", "[]"),
    "adc_bits": _r("6", "16", "", "[]"), "v_pot": _r("-100", "100", "V", "[]"),
    "v_ref": _r("0", "100", "V"), "gyro_sensitivity": _r("0", "100", "V s/rad"),
    "encoder_cpr": _r("1", "100000", "", "[]"),
    # the virtual robot's test hardware (robot files' [virtual], omip.Hardware)
    "sample_time": _r("0.001", "0.05", "s", "[]"), "noise_v": _r("0", "1", "V", "[]"),
    "bias": _r("-0.1", "0.1", "rad", "()"), "rate_tau": _r("0", "1", "s", "[]"),
    "delay": _r("0", "1", "", "[]"),
    # the designs beyond the paper (derive/control/lqr.py; omip_params of the firmware): the
    # LQR's gains: 1e10, the largest power of ten a float holds exactly (a bound must be the
    # same number in single and double precision); a robot whose design needs more (a 4 mm
    # rod with a large joint friction: 5e14 N/rad) is refused by the generator's robot check
    "lqr_k_s": _r("-1e10", "1e10", "N/m", "[]"),
    "lqr_k_angle": _r("-1e10", "1e10", "N/rad", "[]"),
    "lqr_k_v": _r("-1e10", "1e10", "N s/m", "[]"),
    "lqr_k_rate": _r("-1e10", "1e10", "N s/rad", "[]"),
    "outer_k_p": _r("0", "100", "rad/m"), "outer_k_v": _r("0", "100", "rad s/m"),
    "outer_wn": _r("0", "1000", "rad/s"), "outer_zeta": _r("0", "10", ""),
    "outer_limit": _r("0", "1", "rad", "()"),
}
"""One allowed range per input: the C header's parameter checks, the runtime's validation
and the command line's help all read these (through the manifest)."""


def manifest_entry(values: dict | None = None, sources: dict | None = None) -> dict:
    """The scenario as JSON data for ``generated/manifest.json``.

    Parameters
    ----------
    values : dict, optional
        The robot's values of Table 1's symbols (default: Table 1).
    sources : dict, optional
        Where each comes from, by symbol (default: ``"Table 1"``).

    Returns
    -------
    dict
        ``parameters``, ``initial``, ``choices`` and ``ranges``.
    """
    tab = {**table1(), **(values or {})}
    params = {}
    for sym in TABLE1_ORDER:
        info = S.describe(sym)
        params[info.name] = {"value": float(tab[sym]), "exact": str(sp.nsimplify(tab[sym])),
                             "unit": info.unit,
                             "source": (sources or {}).get(sym, "Table 1")}
    return {
        "parameters": params,
        "initial": {k: {"value": float(v), "source": "Table 2"} for k, v in TABLE2.items()},
        "choices": {k: {"value": float(v), "unit": u, "meaning": d}
                    for k, (v, u, d) in CHOICES.items()},
        "ranges": {k: {**asdict(r), "text": r.text()} for k, r in RANGES.items()},
    }
