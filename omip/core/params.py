"""Parameters and initial states, with the paper's Tables 1-2 as defaults and validation.

Every value is checked on construction; a bad one raises :class:`ParameterError` whose
message names the field, the value and the allowed range. Defaults come from
``generated/manifest.json`` (Table 1, Table 2 and the documented choices), never from a
second copy here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from omip.core import artifacts

__all__ = ["Initial", "ParameterError", "Params", "check_named", "check_range", "nominal_label",
           "range_text", "robot_value"]


class ParameterError(ValueError):
    """A parameter or initial value outside its allowed range."""


def check_range(name: str, value: float, low: float, high: float = math.inf, *,
                low_open: bool = True, high_open: bool = True) -> float:
    """``value`` as a finite float within the interval, or a :class:`ParameterError`.

    The message names the field, the value and the allowed interval.

    Parameters
    ----------
    name : str
        The input's name, as the message shows it.
    value : float
        The value to check.
    low, high : float
        The interval's ends.
    low_open, high_open : bool, optional
        Whether each end is excluded (both by default).

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    ParameterError
        When ``value`` is not a finite number within the interval.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    below = v <= low if low_open else v < low
    above = v >= high if high_open else v > high
    if not math.isfinite(v) or below or above:
        lo = ("(" if low_open else "[") + f"{low:g}"
        hi = f"{high:g}" + (")" if high_open else "]")
        raise ParameterError(f"{name} = {value!r} is out of range; allowed {lo}, {hi}")
    return v


def _choice(key: str) -> float:
    return artifacts.scenario()["choices"][key]["value"]


ROBOT_FIELDS = {"I_z": "platform.I_z", "yaw_wn": "control.yaw_wn",
                "yaw_zeta": "control.yaw_zeta", "r_w": "wheels.radius",
                "N_g": "motors.gear_ratio", "eta": "motors.efficiency",
                "K_t": "motors.torque_constant", "R_a": "motors.resistance",
                "V_s": "motors.supply_voltage"}
"""Fields whose default is the robot's value (manifest ``robot.values``)."""


def robot_value(path: str) -> float:
    """A value of the robot the artifacts were generated for.

    Parameters
    ----------
    path : str
        ``section.key`` of the robot description, e.g. ``"platform.I_z"``.

    Returns
    -------
    float
        The value.
    """
    return artifacts.robot()["values"][path]["value"]


def nominal_label() -> str:
    """How reports name the robot's nominal values: ``Table 1`` only where they are the paper's.

    Returns
    -------
    str
        ``"Table 1"`` when every one of Table 1's parameters comes from Table 1 in the robot's
        file, else ``"the NAME robot file"``.
    """
    table = artifacts.scenario()["parameters"].values()
    if all(entry.get("source") == "Table 1" for entry in table):
        return "Table 1"
    return f"the {artifacts.robot()['name']} robot file"


RANGE_KEYS = {"lam": "lambda"}
"""Field names whose range is listed under another name (the paper's lambda)."""


def range_text(name: str) -> str:
    """The allowed range of input ``name``, as stated in messages and ``--help``.

    Parameters
    ----------
    name : str
        An input of the generator's range table (manifest ``scenario.ranges``).

    Returns
    -------
    str
        E.g. ``(0, 1000] kg``.
    """
    return artifacts.ranges()[RANGE_KEYS.get(name, name)]["text"]


def check_named(name: str, value: float, *, key: str | None = None, **bounds: float) -> float:
    """``value`` checked against the generator's range of ``name`` (one table for all).

    A bound given by name in the table (``l_max`` in ``[l_min, 10]``) is looked up in
    ``bounds``; the message then shows both, e.g. ``allowed [l_min = 0.05, 10]``.

    Parameters
    ----------
    name : str
        An input of the range table.
    value : float
        The value to check.
    key : str, optional
        The range table's entry, when it is not ``name`` (e.g. ``I`` for a field
        ``rod_inertia``); messages still name ``name``.
    **bounds : float
        Values of the inputs that the range names as a bound.

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    ParameterError
        When ``value`` lies outside its range.
    """
    r = artifacts.ranges()[key or RANGE_KEYS.get(name, name)]
    linked = r["low"] in bounds
    low = bounds[r["low"]] if linked else float(r["low"])
    try:
        float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    try:
        return check_range(name, value, low, float(r["high"]), low_open=not r["low_closed"],
                           high_open=not r["high_closed"])
    except ParameterError:
        shown = r["text"].replace(r["low"], f"{r['low']} = {low:g}", 1) if linked else r["text"]
        raise ParameterError(f"{name} = {value!r} is out of range; allowed {shown}") from None


@dataclass(frozen=True)
class Params:
    """Plant and controller parameters (SI units).

    Attributes
    ----------
    M, m : float
        Platform and rod mass [kg], > 0.
    l : float
        Distance from the joint to the rod's centre of gravity [m], > 0 (the plant's true l).
    L : float
        Wheel distance from the platform centre [m], > 0.
    g : float
        Gravitational acceleration [m/s^2], > 0.
    lam, K1, K2 : float
        Adaptation gain [m^2 s/rad^2] and backstepping gains [1/s], > 0.
    l_min, l_max : float
        Bounds of the l^ projection [m], l_min <= l_max.
    angle_limit : float
        Envelope of ``|alpha|``, ``|beta|`` [rad]: beyond it the run stops (fall).
    force_max : float
        Wheel force limit [N] (used when saturation is on).
    I, c, k : float
        Rod inertia about its COG [kg m^2], joint and platform viscous friction. The
        paper's model has all three zero (assumption 3).
    I_z : float or None
        Platform inertia about the vertical [kg m^2]; ``None``: the robot's (manifest).
    yaw_wn, yaw_zeta : float or None
        Natural frequency [rad/s] and damping of the heading loop; ``None``: the robot's.
    r_w, N_g, eta, K_t, R_a, V_s : float or None
        The DC motors: wheel radius [m], gear ratio, gearbox efficiency, torque constant
        [N m/A], winding resistance [ohm], supply voltage [V]; ``None``: the robot's.

    Every field is checked against its physical range, the one table the generator writes
    into the manifest (and the C header): :func:`range_text` gives it. Use :meth:`paper` for
    Table 1 and the documented limits.
    """

    M: float
    m: float
    l: float
    L: float
    g: float
    lam: float
    K1: float
    K2: float
    l_min: float
    l_max: float
    angle_limit: float
    force_max: float
    I: float = 0.0
    c: float = 0.0
    k: float = 0.0
    I_z: float | None = None
    yaw_wn: float | None = None
    yaw_zeta: float | None = None
    r_w: float | None = None
    N_g: float | None = None
    eta: float | None = None
    K_t: float | None = None
    R_a: float | None = None
    V_s: float | None = None

    def __post_init__(self) -> None:
        for name, path in ROBOT_FIELDS.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, robot_value(path))
        for f in fields(self):
            if f.name != "l_max":
                object.__setattr__(self, f.name, check_named(f.name, getattr(self, f.name)))
        object.__setattr__(self, "l_max", check_named("l_max", self.l_max, l_min=self.l_min))

    @classmethod
    def paper(cls, **overrides: float) -> Params:
        """Table 1 of the paper and the documented limits, with ``overrides`` applied.

        Parameters
        ----------
        **overrides : float
            Fields to change (validated), e.g. ``l=0.4`` or ``c=1e-3``.

        Returns
        -------
        Params
            The parameters.

        Raises
        ------
        ParameterError
            For an unknown field or a value outside its range.
        """
        tab = {k: v["value"] for k, v in artifacts.scenario()["parameters"].items()}
        base = {**{cls.field(k): v for k, v in tab.items()},  # Table 1, by the manifest
                **{k: robot_value(f"rod.{k}") for k in ("I", "c")},
                "k": robot_value("platform.k"), "force_max": robot_value("motors.force_max"),
                **{k: _choice(k) for k in ("l_min", "l_max", "angle_limit")}}
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ParameterError(f"unknown parameter {sorted(unknown)[0]!r}; known: "
                                 + ", ".join(f.name for f in fields(cls)))
        return cls(**{**base, **overrides})

    def with_(self, **changes: float) -> Params:
        """A copy with ``changes`` (validated).

        Parameters
        ----------
        **changes : float
            Fields to change.

        Returns
        -------
        Params
            The new parameters.
        """
        return replace(self, **changes)

    def value(self, name: str) -> float:
        """The value of the parameter the generated functions call ``name``.

        Parameters
        ----------
        name : str
            A symbol name of the manifest (``"lambda"`` is the field ``lam``).

        Returns
        -------
        float
            The field's value.
        """
        return getattr(self, self.field(name))

    @staticmethod
    def field(name: str) -> str:
        """The field that holds the generated functions' parameter ``name``.

        Parameters
        ----------
        name : str
            A symbol name of the manifest.

        Returns
        -------
        str
            The field's name: ``"lam"`` for ``"lambda"`` (a Python keyword), else ``name``.
        """
        return "lam" if name == "lambda" else name

    def port_vector(self, function_name: str) -> list[float]:
        """The parameter port ``p`` of a generated function, in its manifest order.

        Parameters
        ----------
        function_name : str
            A generated function with a parameter port, e.g. ``"omip_dynamics"``.

        Returns
        -------
        list of float
            The values of the port's elements.
        """
        return [self.value(n) for n in artifacts.elements(function_name, "p")]

    def plant_vector(self) -> list[float]:
        """The generated dynamics' parameter port (``omip_dynamics``: M, m, l, g, I, c, k).

        Returns
        -------
        list of float
            The values in the port's order.
        """
        return self.port_vector("omip_dynamics")

    def as_dict(self) -> dict[str, float]:
        """Plain dictionary of the fields.

        Returns
        -------
        dict
            Field name to value.
        """
        return asdict(self)


@dataclass(frozen=True)
class Initial:
    """Initial state of the closed loop (Table 2 by default).

    Attributes
    ----------
    alpha0, beta0 : float
        Projection angles [rad] (range: :func:`range_text`).
    alphadot0, betadot0 : float
        Their rates [rad/s], finite.
    x0, y0, xdot0, ydot0 : float
        Platform position [m] and velocity [m/s], finite.
    lhat0 : float
        Initial estimate l^(0) [m] (not given by the paper).
    psi0 : float
        Initial heading [rad] (range: :func:`range_text`).
    psidot0 : float
        Initial heading rate [rad/s], finite.
    """

    alpha0: float
    beta0: float
    lhat0: float
    alphadot0: float = 0.0
    betadot0: float = 0.0
    x0: float = 0.0
    y0: float = 0.0
    xdot0: float = 0.0
    ydot0: float = 0.0
    psi0: float = 0.0
    psidot0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("alpha0", "beta0", "lhat0", "psi0"):
            object.__setattr__(self, name, check_named(name, getattr(self, name)))
        for name in ("alphadot0", "betadot0", "x0", "y0", "xdot0", "ydot0", "psidot0"):
            object.__setattr__(self, name, check_range(name, getattr(self, name), -math.inf))

    @classmethod
    def paper(cls, **overrides: float) -> Initial:
        """Table 2 of the paper and the documented l^(0), with ``overrides`` applied.

        Parameters
        ----------
        **overrides : float
            Fields to change (validated), e.g. ``alpha0=0.3``.

        Returns
        -------
        Initial
            The initial state.
        """
        ini = artifacts.scenario()["initial"]
        base = {"alpha0": ini["alpha0"]["value"], "beta0": ini["beta0"]["value"],
                "x0": ini["x0"]["value"], "y0": ini["y0"]["value"], "lhat0": _choice("lhat0")}
        return cls(**{**base, **overrides})

    def vector(self) -> list[float]:
        """The closed-loop state at t = 0, in the manifest's ``state_order['closed_loop']``.

        Returns
        -------
        list of float
            16 values: the 3-D state, ``lhat_x = lhat_y = lhat0``, the outer loop's reference
            filter at rest, and the heading.
        """
        return [0.0 if f is None else getattr(self, f) for f in _initial_fields()]


_INITIAL_FIELD = {"x": "x0", "y": "y0", "alpha": "alpha0", "beta": "beta0", "xdot": "xdot0",
                  "ydot": "ydot0", "alphadot": "alphadot0", "betadot": "betadot0",
                  "lhat_x": "lhat0", "lhat_y": "lhat0", "ref_x": None, "refdot_x": None,
                  "ref_y": None, "refdot_y": None, "psi": "psi0", "psidot": "psidot0"}
"""The :class:`Initial` field of each closed-loop state (None: the state starts at zero)."""


@artifacts.cached
def _initial_fields() -> tuple[str | None, ...]:
    """The :class:`Initial` field of each state, in the manifest's closed-loop order."""
    return tuple(_INITIAL_FIELD[name] for name in artifacts.state_order("closed_loop"))
