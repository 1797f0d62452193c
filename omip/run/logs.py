"""The robot's log: what a run records, in CSV or Parquet, read back with every row checked.

One row per control period. Each column is named ``name [unit]``; the names and units:

============================  =====================  ========================================
column                        units                  what
============================  =====================  ========================================
``t``                         s, ms                  the period's start, strictly increasing
``alpha``, ``beta``           rad, deg               the measured projection angles, or:
``v_alpha``, ``v_beta``       V, mV                  the potentiometers' voltages (Eq. 46)
``psidot`` (optional)         rad/s, deg/s           the gyro's heading rate
``F1`` ... ``Fn``             N                      each wheel's force command (a
                                                     current-controlled driver), or:
``d1`` ... ``dn``             1                      each motor's PWM duty cycle, in [-1, 1]
``V_s`` (optional)            V                      the supply voltage (default: the robot's)
``omega1`` ... ``omegan``     rad/s                  the wheel speeds (optional: encoders)
(optional)
============================  =====================  ========================================

``n`` is the robot's wheel count (:func:`omip.core.artifacts.wheel_count`). The inputs (the
force commands or the duty cycles) are held over the period that starts at their row; the
angles and the rate are measured at its start. A potentiometer reading at or beyond its end
stop is saturated and refused (the log cannot say where the rod was).

:func:`read_log` refuses a bad log with one line that names the row and the column
(:class:`LogError`); :func:`write_log` writes a run of the virtual robot
(:func:`omip.run.experiment.run_experiment`, :func:`omip.run.sampled.run`) in this format.
"""

from __future__ import annotations

import csv
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from omip.core import artifacts
from omip.core.params import ParameterError
from omip.model.layout import param_layout
from omip.model.loop import LoopSpec
from omip.run.simulation import Simulation

__all__ = ["FORMATS", "Log", "LogError", "columns", "read_log", "write_log"]

FORMATS = (".csv", ".parquet")
"""The file types of a log, by suffix."""

_UNITS = {"time": {"s": 1.0, "ms": 1e-3}, "angle": {"rad": 1.0, "deg": math.pi / 180},
          "rate": {"rad/s": 1.0, "deg/s": math.pi / 180}, "volt": {"V": 1.0, "mV": 1e-3},
          "force": {"N": 1.0}, "duty": {"1": 1.0}}
_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[([^\]]*)\]\s*$")


class LogError(ParameterError):
    """A log that cannot be used: the message names the file, the row and the column."""


def columns() -> dict[str, str]:
    """Every column a log may have, to its kind of unit.

    Returns
    -------
    dict
        Column name (``t``, ``alpha`` ..., ``F1`` ... for the robot's wheels) to its kind
        (``time``, ``angle``, ``rate``, ``volt``, ``force``, ``duty``).
    """
    n = artifacts.wheel_count()
    wheels = {**{f"F{i + 1}": "force" for i in range(n)},
              **{f"d{i + 1}": "duty" for i in range(n)},
              **{f"omega{i + 1}": "rate" for i in range(n)}}
    return {"t": "time", "alpha": "angle", "beta": "angle", "v_alpha": "volt",
            "v_beta": "volt", "psidot": "rate", "V_s": "volt", **wheels}


@dataclass(frozen=True)
class Log:
    """A checked log, in SI units.

    Attributes
    ----------
    name : str
        The file's name.
    sha256 : str
        The file's hash.
    t : numpy.ndarray
        The periods' starts [s], strictly increasing.
    angles : numpy.ndarray
        ``(rows, 2)``: the measured ``alpha, beta`` [rad] (voltages turned into angles).
    gyro : numpy.ndarray or None
        The heading rate [rad/s], if logged.
    inputs : numpy.ndarray
        ``(rows, n)``: each wheel's force command [N] or duty cycle.
    kind : str
        ``"force"`` or ``"duty"``.
    supply : numpy.ndarray
        The supply voltage [V] per row.
    speeds : numpy.ndarray or None
        The wheel speeds [rad/s], if logged.
    """

    name: str
    sha256: str
    t: np.ndarray
    angles: np.ndarray
    gyro: np.ndarray | None
    inputs: np.ndarray
    kind: str
    supply: np.ndarray
    speeds: np.ndarray | None

    @property
    def rows(self) -> int:
        """The number of periods."""
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """The logged time [s], from the first period's start to the last's end."""
        return float(self.t[-1] - self.t[0] + np.median(np.diff(self.t)))


def _raw(path: Path) -> tuple[list[str], np.ndarray]:
    """The header and the numbers of a CSV or Parquet file (a cell that is no number: NaN)."""
    if path.suffix == ".parquet":
        try:
            import pyarrow.parquet as pq  # noqa: PLC0415 - optional (the sweep extra)
        except ImportError:
            raise LogError(f"{path.name}: reading Parquet needs pyarrow (pip install "
                           "'omip[sweep]'), or write the log as CSV") from None
        try:
            table = pq.read_table(path)
        except Exception as exc:  # any unreadable file: one line
            raise LogError(f"{path.name}: not a Parquet file ({exc})") from None
        header = list(table.column_names)
        try:
            data = np.column_stack([np.asarray(table.column(c).to_numpy(zero_copy_only=False),
                                               dtype=float) for c in header])
        except (TypeError, ValueError):
            raise LogError(f"{path.name}: a column holds something that is not a number"
                           ) from None
        return header, data
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise LogError(f"{path.name}: empty file; a log needs a header row and data rows")
    header, body = rows[0], [r for r in rows[1:] if r]
    data = np.full((len(body), len(header)), np.nan)
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise LogError(f"{path.name}: row {i + 1} (line {i + 2}) has {len(row)} fields; "
                           f"the header has {len(header)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise LogError(f"{path.name}: row {i + 1} (line {i + 2}), column {header[j]!r}:"
                               f" {cell!r} is not a number") from None
    return header, data


def _parse_header(name: str, header: list[str]) -> dict[str, tuple[int, float]]:
    """Column name to (its index, its factor to SI), every name and unit checked."""
    known, out = columns(), {}
    for j, text in enumerate(header):
        match = _HEADER.match(text)
        if match is None:
            raise LogError(f"{name}: column {j + 1} {text!r} is not 'name [unit]' (e.g. "
                           "'alpha [rad]')")
        col, unit = match.group(1), match.group(2).strip()
        if col not in known:
            raise LogError(f"{name}: column {j + 1} {col!r} is not a log column; the columns: "
                           + ", ".join(known))
        if col in out:
            raise LogError(f"{name}: column {col!r} appears twice")
        units = _UNITS[known[col]]
        if unit not in units:
            raise LogError(f"{name}: column {col!r}: unknown unit {unit!r}; allowed: "
                           + ", ".join(units))
        out[col] = (j, units[unit])
    return out


def _pick(name: str, cols: dict, *choices: tuple[str, ...]) -> tuple[str, ...]:
    """The first complete set of ``choices`` in the log, or a one-line error."""
    for names in choices:
        if all(c in cols for c in names):
            others = [c for other in choices if other != names for c in other if c in cols]
            if others:
                raise LogError(f"{name}: columns {', '.join(names)} and {others[0]} both "
                               "given; give one set")
            return names
    wanted = " or ".join(", ".join(f"{c} [{next(iter(_UNITS[columns()[c]]))}]" for c in names)
                         for names in choices)
    missing = next(c for c in choices[0] if c not in cols)
    raise LogError(f"{name}: no column {missing!r}; the log needs {wanted}")


def _typed(path: str | Path) -> Path:
    """``path`` as a Path, refused unless it ends in one of :data:`FORMATS`."""
    path = Path(path)
    if path.suffix not in FORMATS:
        raise LogError(f"{path.name}: unknown log type {path.suffix or '(none)'!r}; allowed: "
                       + ", ".join(FORMATS))
    return path


def read_log(path: str | Path) -> Log:
    """Read and check a log (see the module docstring for the format).

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` file.

    Returns
    -------
    Log
        The log in SI units.

    Raises
    ------
    LogError
        A missing or unknown column, an unknown unit, a cell that is no finite number, time
        that does not increase, a saturated potentiometer, a duty cycle outside [-1, 1], a
        supply voltage not above zero, or fewer than 20 rows: the message names the row
        (1 is the first data row) and the column.
    """
    path = _typed(path)
    name = path.name
    if not path.is_file():
        raise LogError(f"{name}: no such file ({path})")
    header, data = _raw(path)
    cols = _parse_header(name, header)
    n = artifacts.wheel_count()
    if "t" not in cols:
        raise LogError(f"{name}: no column 't'; the log needs t [s]")
    angle_cols = _pick(name, cols, ("alpha", "beta"), ("v_alpha", "v_beta"))
    input_cols = _pick(name, cols, tuple(f"F{i + 1}" for i in range(n)),
                       tuple(f"d{i + 1}" for i in range(n)))
    speed_cols = tuple(f"omega{i + 1}" for i in range(n))
    if any(c in cols for c in speed_cols):
        _pick(name, cols, speed_cols)
    if data.shape[0] < 20:
        raise LogError(f"{name}: {data.shape[0]} data rows; a log needs at least 20")
    table = _Table(name, header, data, cols)
    for col in cols:  # every cell, the unused columns too
        table.get(col)
    t = table.get("t")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        what = "repeats" if steps[i - 1] == 0 else "goes back from"
        raise LogError(f"{name}: row {i + 1}, column {table.label('t')!r}: time {what} the "
                       f"previous row's ({t[i - 1]:g} s to {t[i]:g} s); it must increase")
    angles = np.column_stack([_angle(table, col) for col in angle_cols])
    inputs = np.column_stack([table.get(c) for c in input_cols])
    kind = "force" if input_cols[0].startswith("F") else "duty"
    if kind == "duty":
        i, k = np.unravel_index(np.argmax(np.abs(inputs)), inputs.shape)
        if abs(inputs[i, k]) > 1:
            raise LogError(f"{name}: row {i + 1}, column {table.label(input_cols[k])!r}: "
                           f"duty cycle {inputs[i, k]:g} is outside [-1, 1]")
    values = artifacts.robot()["values"]
    supply = (table.get("V_s") if "V_s" in cols else
              np.full(t.size, values["motors.supply_voltage"]["value"]))
    if np.any(supply <= 0):
        i = int(np.flatnonzero(supply <= 0)[0])
        raise LogError(f"{name}: row {i + 1}, column {table.label('V_s')!r}: supply voltage "
                       f"{supply[i]:g} V; it must be above 0")
    return Log(name, hashlib.sha256(path.read_bytes()).hexdigest(), t, angles,
               table.get("psidot") if "psidot" in cols else None, inputs, kind, supply,
               np.column_stack([table.get(c) for c in speed_cols])
               if speed_cols[0] in cols else None)


@dataclass(frozen=True)
class _Table:
    """A log's numbers by column, each read in SI units with its cells checked."""

    name: str
    header: list
    data: np.ndarray
    cols: dict

    def label(self, col: str) -> str:
        return self.header[self.cols[col][0]]

    def get(self, col: str) -> np.ndarray:
        j, factor = self.cols[col]
        values = self.data[:, j]
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise LogError(f"{self.name}: row {bad[0] + 1}, column {self.header[j]!r}: not a "
                           "finite number")
        return values * factor


def _angle(table: _Table, col: str) -> np.ndarray:
    """A measured angle [rad], a voltage turned into one by Eq. 46; a saturated reading refused."""
    values = artifacts.robot()["values"]
    half = math.radians(values["sensor.travel_deg"]["value"]) / 2
    v_lo, v_hi = values["sensor.v_min"]["value"], values["sensor.v_max"]["value"]
    raw = table.get(col)
    if col.startswith("v_"):
        out = np.flatnonzero((raw <= v_lo) | (raw >= v_hi))
        limit = f"in ({v_lo:g}, {v_hi:g}) V, inside the end stops"
        angle = np.asarray(artifacts.function("sensor_angle")(raw[None, :], v_lo, v_hi)).ravel()
    else:
        out = np.flatnonzero(np.abs(raw) >= half)
        limit = f"in ({-half:.6g}, {half:.6g}) rad, inside the end stops"
        angle = raw
    if out.size:
        i = int(out[0])
        raise LogError(f"{table.name}: row {i + 1}, column {table.label(col)!r}: the "
                       f"potentiometer is saturated ({table.data[i, table.cols[col][0]]:g}); "
                       f"a reading must be {limit}")
    return angle


def log_table(sim: Simulation) -> tuple[list[str], np.ndarray]:
    """A run as a log's header and rows: the measured angles, the heading rate, the forces.

    Parameters
    ----------
    sim : Simulation
        A sampled run of the virtual robot (its signals ``alpha_m``, ``beta_m``).

    Returns
    -------
    header : list of str
        ``t [s], alpha [rad], beta [rad], psidot [rad/s], F1 [N] ..., V_s [V],
        omega1 [rad/s] ...``.
    rows : numpy.ndarray
        One row per control period: the angles as the ADC read them, the true heading rate
        and wheel speeds (the virtual robot's gyro and encoders are exact), and each wheel's
        force command over the period (what the controller sent its current-controlled
        driver, after the firmware's clip at ``force_max``; where the motor runs out of
        voltage the wheel gives less, as on a robot).
    """
    if "alpha_m" not in sim.s or "P" not in sim.meta:
        raise LogError("the run has no measured angles (alpha_m, beta_m) or no parameter "
                       "vector: only a sampled run of the virtual robot can be written as a "
                       "log")
    supply = (sim.params.V_s,) * sim.t.size
    header = ["t [s]", "alpha [rad]", "beta [rad]", "psidot [rad/s]",
              *(f"{w} [N]" for w in sim.wheels), "V_s [V]",
              *(f"omega{i + 1} [rad/s]" for i in range(len(sim.wheels)))]
    rows = np.column_stack([sim.t, sim.s["alpha_m"], sim.s["beta_m"], sim.x["psidot"],
                            _commands(sim).T, supply, _speeds(sim).T])
    return header, rows


def _along(sim: Simulation, build) -> np.ndarray:
    """``build(z, F, P)`` at every row (the state, the held ``F_x, F_y``, the run's ``P``)."""
    order = artifacts.state_order("closed_loop")
    z, f = ca.SX.sym("z", len(order)), ca.SX.sym("F", 2)
    P = ca.SX.sym("P", param_layout().size)
    g = ca.Function("log_column", [z, f, P], [build(z, f, P)])
    Z = np.array([sim.x[n] for n in order])
    F = np.vstack([sim.s["F_x"], sim.s["F_y"]])
    return np.asarray(g.map(Z.shape[1])(Z, F, np.asarray(sim.meta["P"], float)))


def _commands(sim: Simulation) -> np.ndarray:
    """Each wheel's force command along the run: the allocation of the held ``(F_x, F_y)``."""
    return _along(sim, lambda z, f, P: LoopSpec.allocate(f, z, P)[0])


def _speeds(sim: Simulation) -> np.ndarray:
    """The wheels' true speeds along the run (the virtual robot's encoders are exact)."""
    return _along(sim, lambda z, _f, P: LoopSpec.wheel_speeds(z, P))


def write_log(sim: Simulation, path: str | Path) -> Path:
    """Write a run of the virtual robot as a log (CSV or Parquet, by the suffix).

    Every period of the run (a run that stopped early ends there); the last row's inputs
    are what the robot would hold next.

    Parameters
    ----------
    sim : Simulation
        A sampled run (:func:`omip.run.experiment.run_experiment`,
        :func:`omip.run.sampled.run`).
    path : str or Path
        The ``.csv`` or ``.parquet`` file to write.

    Returns
    -------
    Path
        The file written.
    """
    path = _typed(path)
    header, rows = log_table(sim)
    if path.suffix == ".parquet":
        import pyarrow as pa  # noqa: PLC0415 - optional (the sweep extra)
        import pyarrow.parquet as pq  # noqa: PLC0415

        pq.write_table(pa.table({h: rows[:, j] for j, h in enumerate(header)}), path)
        return path
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([repr(float(v)) for v in row] for row in rows)
    return path
