"""A robot description: the TOML file a user writes for their own omnidirectional pendulum.

The schema (:data:`SCHEMA`) is the one list of keys; the documentation, the validation and
the generated manifest read it. Every value is a number, or a table with the number and
where it comes from::

    name = "my-robot"                       # letters, digits, '-' and '_'
    description = "four wheels, 30 cm rod"  # optional

    [platform]
    M = { value = 0.5, source = "Table 1" }             # given by a reference
    I_z = { value = 0.01, assumed = "uniform disc" }    # not given: the reasoning
    L = 0.2                                             # measured (no note)

    [wheels]
    angles_deg = [45, 135, 225, 315]

A key that the schema does not know, a missing key, a value outside its range (the ranges
are :data:`derive.model.scenario.RANGES`, the one table of ranges) or a wheel layout that
cannot produce every planar force and yaw moment is a :class:`RobotError` whose message names
the file, the key and the allowed range or the reason.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import sympy as sp

from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model import wheels

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
"""The repository's robot descriptions (``robots/viet2012.toml`` is the paper's)."""
PAPER_FILE = ROBOTS / "viet2012.toml"


@dataclass(frozen=True)
class Key:
    """One key of the schema.

    Attributes
    ----------
    section, name : str
        Where it sits: ``[section] name``.
    range_key : str
        Its entry in :data:`derive.model.scenario.RANGES`.
    meaning : str
        What it is, for the documentation and the manifest.
    symbol : sympy.Symbol or None
        The derivation's symbol it sets, if any.
    default : Default or None
        The value when the file leaves the key out (None: the key is required).
    integer : bool
        Whether only whole numbers are allowed.
    """

    section: str
    name: str
    range_key: str
    meaning: str
    symbol: sp.Symbol | None = None
    default: Default | None = None
    integer: bool = False

    @property
    def path(self) -> str:
        """``section.name``."""
        return f"{self.section}.{self.name}"

    @property
    def unit(self) -> str:
        """The unit, from the range table."""
        return SC.RANGES[self.range_key].unit


@dataclass(frozen=True)
class Default:
    """The value of a key the file leaves out: a function of the keys before it, and why.

    Attributes
    ----------
    value : callable
        ``value(get)`` with ``get(path)`` the exact value of an earlier key.
    reason : str
        How the default is chosen, as the manifest and the documentation state it.
    """

    value: Callable[[Callable[[str], sp.Rational]], sp.Rational]
    reason: str


def _const(value: str, reason: str) -> Default:
    return Default(lambda _get: sp.Rational(value), reason)


def _same(path: str) -> Default:
    return Default(lambda get: get(path), f"the model's value, [{path.replace('.', '] ')}")


def _stall_force(get: Callable[[str], sp.Rational]) -> sp.Rational:
    """The force at the rim of a stalled motor on the full supply: eta N_g K_t V_s/(R_a r_w)."""
    return (get("motors.efficiency") * get("motors.gear_ratio") * get("motors.torque_constant")
            * get("motors.supply_voltage") / (get("motors.resistance") * get("wheels.radius")))


def _k(section: str, name: str, meaning: str, symbol: sp.Symbol | None = None,
       range_key: str | None = None, default: Default | None = None,
       integer: bool = False) -> Key:
    return Key(section, name, range_key or name, meaning, symbol, default, integer)


SCHEMA: tuple[Key, ...] = (
    _k("platform", "M", "mass of the platform with its wheels and motors", S.M),
    _k("platform", "L", "distance from a wheel's contact point to the platform centre", S.L),
    _k("platform", "I_z", "moment of inertia of the platform about the vertical axis"),
    _k("platform", "k", "viscous friction of the platform per axis", S.k),
    _k("rod", "m", "mass of the rod", S.m),
    _k("rod", "l", "distance from the joint to the rod's centre of gravity", S.l),
    _k("rod", "I", "moment of inertia of the rod about a transverse axis through its COG",
       S.I),
    _k("rod", "c", "viscous friction of the universal joint per angle", S.c),
    _k("wheels", "radius", "omni-wheel radius", S.r_w, "r_w"),
    _k("motors", "gear_ratio", "motor turns per wheel turn", S.N_g, "N_g"),
    _k("motors", "efficiency", "gearbox efficiency, driving and braking", S.eta, "eta"),
    _k("motors", "torque_constant", "motor torque per ampere (= back-EMF per rad/s)", S.K_t,
       "K_t"),
    _k("motors", "resistance", "winding resistance", S.R_a, "R_a"),
    _k("motors", "supply_voltage", "supply voltage of the motor drivers", S.V_s, "V_s"),
    _k("motors", "force_max", "largest wheel force commanded (the drivers' saturation and "
       "the controller's guard)", default=Default(
           _stall_force, "the motors' stall force at the rim on the full supply, "
           "eta N_g K_t V_s / (R_a r_w)")),
    _k("sensor", "travel_deg", "angle spanned by a potentiometer between its end stops "
       "(Eq. 46)"),
    _k("sensor", "adc_bits", "resolution of the ADC that reads the potentiometers",
       default=_const("10", "a 10-bit ADC, as the paper's PIC18F452"), integer=True),
    _k("sensor", "v_min", "potentiometer voltage at the end stop of negative angle",
       range_key="v_pot", default=_const("0", "a potentiometer across a 0-5 V reference")),
    _k("sensor", "v_max", "potentiometer voltage at the end stop of positive angle",
       range_key="v_pot", default=_const("5", "a potentiometer across a 0-5 V reference")),
    _k("sensor", "adc_vref", "reference voltage of that ADC: a code is the input voltage "
       "over it, times 2^adc_bits, rounded down (the firmware's transfer)", range_key="v_ref",
       default=_const("5", "the 5 V supply of a 5 V microcontroller's ADC (AVcc)")),
    _k("sensor", "gyro_sensitivity", "output of the heading's analog rate gyro per unit of "
       "heading rate (the firmware's third ADC channel)",
       default=_const("0.344", "6 mV per deg/s, an analog MEMS rate gyro of +-300 deg/s")),
    _k("sensor", "gyro_zero", "output of the rate gyro at rest", range_key="v_pot",
       default=_const("2.5", "mid-supply of a 5 V gyro")),
    _k("sensor", "encoder_cpr", "cycles per motor turn of each motor's quadrature encoder "
       "(the firmware's odometry counts their four edges)",
       default=_const("12", "a small geared motor's magnetic encoder"), integer=True),
    _k("environment", "g", "gravitational acceleration", S.g),
    _k("control", "K1", "backstepping gain of the tracking error", S.K1),
    _k("control", "K2", "backstepping gain of the backstepping error", S.K2),
    _k("control", "lambda", "adaptation gain of l^", S.lam),
    _k("control", "yaw_wn", "natural frequency of the heading loop"),
    _k("control", "yaw_zeta", "damping ratio of the heading loop"),
    # the virtual robot: what the model leaves out, for the virtual experiment and the studies
    _k("virtual", "sample_time", "control period of the sampled loop",
       default=_const("0.01", "100 Hz, a rate a small microcontroller keeps")),
    _k("virtual", "noise_v", "standard deviation of the potentiometers' voltage noise",
       default=_const("0.005", "5 mV, about one step of a 10-bit ADC over 5 V")),
    _k("virtual", "bias", "angle bias of both potentiometers (a mounting error)",
       default=_const("0", "none")),
    _k("virtual", "rate_tau", "time constant of the filter of the measured angles' rates",
       default=_const("0.02", "twice the default control period")),
    _k("virtual", "delay", "samples of command delay (0 or 1)",
       default=_const("0", "none"), integer=True),
    _k("virtual", "I", "the virtual rod's inertia about its COG, where the real rod differs "
       "from the model", default=_same("rod.I")),
    _k("virtual", "c", "the virtual joint's viscous friction, where it differs from the "
       "model", default=_same("rod.c")),
    _k("virtual", "k", "the virtual platform's viscous friction, where it differs from the "
       "model", default=_same("platform.k")),
)
"""Every numeric key of a robot file, by section (besides ``[wheels] angles_deg``). A key
with a ``default`` may be left out; a section of such keys only may be left out whole."""

TOP_KEYS = ("name", "description")
NOTES = ("source", "assumed", "identified")
NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")


class RobotError(ValueError):
    """A robot description that is not valid: the message names the key and its range."""


@dataclass(frozen=True)
class Value:
    """One value of a robot file, exact, with where it comes from.

    Attributes
    ----------
    exact : sympy.Rational
        The value as written (a decimal is exact).
    note : str
        ``"source"``, ``"assumed"``, ``"identified"`` (estimated from logs by ``omip
        identify``), ``"default"`` (left out of the file: :class:`Default`)
        or ``""`` (a plain number: measured by the user).
    text : str
        The source, the reasoning or the default's.
    """

    exact: sp.Rational
    note: str = ""
    text: str = ""


@dataclass(frozen=True)
class Robot:
    """A validated robot description.

    Attributes
    ----------
    name, description : str
        As in the file.
    values : tuple of (str, Value)
        Every key of :data:`SCHEMA` (``section.name``) with its value.
    angles_deg : tuple of sympy.Rational
        The wheels' angular positions [deg], counter-clockwise from the body's x axis.
    """

    name: str
    description: str
    values: tuple[tuple[str, Value], ...]
    angles_deg: tuple[sp.Rational, ...]

    def value(self, path: str) -> sp.Rational:
        """The exact value of ``section.name``."""
        return dict(self.values)[path].exact

    def symbol_values(self) -> dict[sp.Symbol, sp.Rational]:
        """The derivation's symbols this robot sets, to their exact values."""
        return {k.symbol: self.value(k.path) for k in SCHEMA if k.symbol is not None}

    def sources(self) -> dict[sp.Symbol, str]:
        """Where each of :meth:`symbol_values` comes from, as the manifest states it."""
        out = {}
        for k in SCHEMA:
            if k.symbol is not None:
                v = dict(self.values)[k.path]
                out[k.symbol] = (v.text if v.note == "source" else
                                 f"{v.note}: {v.text}" if v.note else f"robot file {self.name}")
        return out

    @property
    def angles(self) -> tuple[sp.Expr, ...]:
        """The wheel angles [rad], exact."""
        return tuple(a * sp.pi / 180 for a in self.angles_deg)

    def layout(self) -> wheels.WheelLayout:
        """The robot's wheel balance and allocation (:func:`derive.model.wheels.layout`)."""
        return wheels.layout(self.angles)

    def manifest_entry(self) -> dict:
        """The robot as JSON data for the manifest (every value with its unit and note)."""
        entries = {}
        for key in SCHEMA:
            v = dict(self.values)[key.path]
            entries[key.path] = {"value": float(v.exact), "exact": str(v.exact),
                                 "unit": key.unit, "meaning": key.meaning,
                                 **({v.note: v.text} if v.note else {})}
        return {"name": self.name, "description": self.description,
                "wheels": {"count": len(self.angles_deg),
                           "angles_deg": [float(a) for a in self.angles_deg]},
                "values": entries}


def _exact(value: float | int) -> sp.Rational:
    return sp.Rational(str(value))  # the decimal as written: 0.2 is 1/5


def _check_range(where: str, key: str, value: object, range_key: str) -> sp.Rational:
    rng = SC.RANGES[range_key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value):
        raise RobotError(f"{where}: {key} = {value!r} is not a finite number; allowed "
                         f"{rng.text()} {rng.unit}".rstrip())
    lo, hi = float(rng.low), float(rng.high)
    below = value < lo if rng.low_closed else value <= lo
    above = value > hi if rng.high_closed else value >= hi
    if below or above:
        raise RobotError(f"{where}: {key} = {value!r} is out of range; allowed {rng.text()} "
                         f"{rng.unit}".rstrip())
    return _exact(value)


def _entry(where: str, key: Key, raw: object) -> Value:
    label = f"[{key.section}] {key.name}"
    number = raw.get("value") if isinstance(raw, dict) else raw
    if key.integer and not (isinstance(number, int) and not isinstance(number, bool)):
        rng = SC.RANGES[key.range_key]
        raise RobotError(f"{where}: {label} = {number!r} is not a whole number; allowed "
                         f"integers in {rng.text()} {rng.unit}".rstrip())
    if isinstance(raw, dict):
        unknown = sorted(set(raw) - {"value", *NOTES})
        if unknown:
            raise RobotError(f"{where}: {label} has an unknown field {unknown[0]!r}; allowed: "
                             "value, " + ", ".join(NOTES))
        notes = [n for n in NOTES if n in raw]
        if "value" not in raw or len(notes) > 1:
            raise RobotError(f"{where}: {label} must be a number or {{ value = ..., NOTE = "
                             "\"...\" }, with one NOTE of " + ", ".join(NOTES))
        text = raw[notes[0]] if notes else ""
        if not isinstance(text, str) or (notes and not text.strip()):
            raise RobotError(f"{where}: {label}: {notes[0]} must be a non-empty string")
        return Value(_check_range(where, label, raw["value"], key.range_key),
                     notes[0] if notes else "", text)
    return Value(_check_range(where, label, raw, key.range_key))


def _angles(where: str, raw: object) -> tuple[sp.Rational, ...]:
    count = SC.RANGES["wheel_count"]
    if not isinstance(raw, list):
        raise RobotError(f"{where}: [wheels] angles_deg must be a list of angles [deg]")
    if not float(count.low) <= len(raw) <= float(count.high):
        raise RobotError(f"{where}: [wheels] angles_deg has {len(raw)} wheels; allowed "
                         f"{count.text()}")
    return tuple(_check_range(where, f"[wheels] angles_deg[{i}]", a, "wheel_angle_deg")
                 for i, a in enumerate(raw))


def _values(where: str, data: dict, sections: set[str]) -> dict[str, Value]:
    """Every key of :data:`SCHEMA` from the file's sections, the left-out ones defaulted."""
    values: dict[str, Value] = {}
    for section in sorted(sections):
        keys = [k for k in SCHEMA if k.section == section]
        allowed = [k.name for k in keys] + (["angles_deg"] if section == "wheels" else [])
        table = data.get(section, {} if all(k.default for k in keys) else None)
        if not isinstance(table, dict):
            raise RobotError(f"{where}: missing section [{section}] (keys: "
                             f"{', '.join(allowed)})")
        for extra in sorted(set(table) - set(allowed)):
            raise RobotError(f"{where}: unknown key [{section}] {extra}; allowed: "
                             + ", ".join(allowed))
        for key in keys:
            if key.name in table:
                values[key.path] = _entry(where, key, table[key.name])
            elif key.default is None:
                rng = SC.RANGES[key.range_key]
                raise RobotError(f"{where}: missing [{section}] {key.name} ({key.meaning}, in "
                                 f"{rng.text()} {rng.unit})".replace(" )", ")"))
    for key in SCHEMA:  # the defaults, from the values given (in the schema's order)
        if key.path not in values:
            exact = key.default.value(lambda path: values[path].exact)
            _check_range(where, f"[{key.section}] {key.name} (default: {key.default.reason})",
                         float(exact), key.range_key)
            values[key.path] = Value(exact, "default", key.default.reason)
    return values


def parse(data: dict, where: str = "robot") -> Robot:
    """Validate parsed TOML data as a robot description.

    Parameters
    ----------
    data : dict
        The file's content, as from :func:`tomllib.loads`.
    where : str, optional
        The file's name, for the messages.

    Returns
    -------
    Robot
        The description.

    Raises
    ------
    RobotError
        For an unknown or missing key, a value outside its range, or a wheel layout that
        cannot produce every planar force and yaw moment.
    """
    sections = {k.section for k in SCHEMA}
    for top in data:
        if top not in TOP_KEYS and top not in sections:
            raise RobotError(f"{where}: unknown key {top!r}; allowed: "
                             + ", ".join([*TOP_KEYS, *(f"[{s}]" for s in sorted(sections))]))
    name = data.get("name")
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise RobotError(f"{where}: name = {name!r} must be 1-64 letters, digits, '-' or '_'")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise RobotError(f"{where}: description must be a string")
    values = _values(where, data, sections)
    if values["sensor.v_max"].exact <= values["sensor.v_min"].exact:
        raise RobotError(f"{where}: [sensor] v_max = {float(values['sensor.v_max'].exact):g} "
                         f"must exceed v_min = {float(values['sensor.v_min'].exact):g} V")
    if "angles_deg" not in data["wheels"]:
        raise RobotError(f"{where}: missing [wheels] angles_deg (the wheels' positions [deg])")
    angles = _angles(where, data["wheels"]["angles_deg"])
    robot = Robot(name, description, tuple((k.path, values[k.path]) for k in SCHEMA), angles)
    l_max = float(SC.CHOICES["l_max"][0])
    if float(robot.value("rod.l")) > l_max:
        raise RobotError(f"{where}: [rod] l = {float(robot.value('rod.l')):g} is beyond the "
                         f"controller's projection bound l_max = {l_max:g} m")
    try:
        robot.layout()
    except wheels.LayoutError as err:
        raise RobotError(f"{where}: [wheels] angles_deg = "
                         f"{[float(a) for a in angles]}: {err}") from None
    return robot


def load(path: Path | str) -> Robot:
    """Read and validate a robot description file.

    Parameters
    ----------
    path : pathlib.Path or str
        The TOML file.

    Returns
    -------
    Robot
        The description.

    Raises
    ------
    RobotError
        For a file that cannot be read or parsed, or any problem :func:`parse` finds.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})"
                         ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotError(f"{path}: not valid TOML ({exc})") from None
    return parse(data, str(path))


@cache
def paper() -> Robot:
    """The paper's robot, ``robots/viet2012.toml``: the repository's ``generated/``.

    Returns
    -------
    Robot
        Table 1's values and the documented assumptions.
    """
    return load(PAPER_FILE)


def schema_rows() -> list[tuple[str, str, str, str]]:
    """The schema as table rows for the documentation: key, unit, range, meaning.

    Returns
    -------
    list of tuple of str
        One row per key, ``[wheels] angles_deg`` included.
    """
    rows = [(f"[{k.section}] {k.name}", k.unit,
             SC.RANGES[k.range_key].text() + (", whole" if k.integer else ""),
             k.meaning + (f"; if left out: {k.default.reason}" if k.default else ""))
            for k in SCHEMA]
    rows.insert(8, ("[wheels] angles_deg", "deg",
                    (f"{SC.RANGES['wheel_count'].text()} wheels, each in "
                    f"{SC.RANGES['wheel_angle_deg'].text()}"),
                    "angular positions of the wheels, counter-clockwise from the body x axis"))
    return rows


def schema_table() -> str:
    """The schema as a reStructuredText list-table (``docs/robots.rst`` holds it).

    Returns
    -------
    str
        The table.
    """
    lines = [".. list-table::", "   :header-rows: 1", "   :widths: 25 12 22 41", "",
             "   * - key", "     - unit", "     - range", "     - meaning"]
    for key, unit, rng, meaning in schema_rows():
        lines += [f"   * - ``{key}``", f"     - {unit or '-'}", f"     - ``{rng}``",
                  f"     - {meaning}"]
    return "\n".join(lines) + "\n"
