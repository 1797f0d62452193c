"""Processor in the loop: the reference firmware on the simulated ATmega328P against the robot.

The unmodified firmware image (``firmware/avr``, built by its Makefile from a generated tree)
runs in simavr through ``libsimavr``, cycle by cycle (``pil.c`` beside this module). Every
slice of cycles the virtual robot advances at the duty cycles the chip's timers and direction
pins give: the coupled 3-D rod with the virtual robot's inertia and frictions, each wheel's
DC motor driven by its duty cycle against its back-EMF (``motor_force``), and the rims'
travels. The chip's inputs follow: the potentiometers' voltages (Eq. 46's inverse, with the
virtual experiment's noise and bias), the heading gyro's, and the encoders' quadrature pins,
edge by edge. The firmware knows nothing of this; it reads its pins and registers.

Software in the loop (:func:`run_sil`) is the same firmware core (``omip_fw.c``) and the same
controller compiled for this computer, called at each period's start with the same ADC model
and counts, its output acting after a chosen latency: the chip's run with the chip taken away.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import json
import math
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from omip.core import artifacts, jit
from omip.core.params import Initial, ParameterError, Params, check_named
from omip.model.designs import gains_for
from omip.model.layout import param_layout, param_vector, signals
from omip.model.loop import LoopSpec
from omip.run.experiment import Hardware, travel
from omip.run.simulation import Simulation, assemble

__all__ = ["ANGLE_TOLERANCE", "FAULTS", "FIRMWARE", "LAWS", "STATUS_BITS", "VARIANTS", "PilRun",
           "agree", "build_firmware", "exact_duty", "missing", "parse_frames", "plant_function",
           "replay", "run_pil", "run_sil", "simulation", "unwrapped"]

_WHEEL_FIRMWARE = Path(__file__).resolve().parents[1] / "_firmware"
FIRMWARE = (_WHEEL_FIRMWARE if _WHEEL_FIRMWARE.is_dir()
            else Path(__file__).resolve().parents[2] / "firmware" / "avr")
"""The reference firmware's sources: the wheel's copy (``omip/_firmware``) when installed, else
the checkout's ``firmware/avr``."""

VARIANTS = ("fixed", "float")
"""The firmware's controllers: ``omip_q_*_period`` or ``omip_period`` in single precision."""

LAWS = {"lqr": "lqr", "outer": "backstepping-outer", "adaptive": "adaptive"}
"""The firmware's laws (its Makefile's ``LAW``), by the controller name the studies use."""

FAULTS = ("none", "pot-open", "stuck-adc", "gyro-rail", "overrun")
"""Faults on the wire: a potentiometer disconnected (its ADC input at 0 V), the first ADC
channel stuck at its last value, the gyro's output at the rail, and a period made slower than
the period on purpose (the firmware built with a delay after the controller)."""

STATUS_BITS = {"envelope": 1, "pot-rail": 2, "gyro-rail": 4, "controller": 8, "overrun": 16,
               "adc-timeout": 32, "adc-stuck": 64, "saturated": 128}
"""The telemetry's status bits (``firmware/avr/omip_fw.h``)."""

FAULT_MASK = 127
"""The status bits that latch (every one of :data:`STATUS_BITS` but ``saturated``)."""

F_CPU = 16_000_000
SLICE = 400
"""Cycles between two plant steps (25 us at 16 MHz: under one encoder edge at full speed)."""

FALL = 1.5
"""The tilt [rad] past which a run ends: the rod on the floor, where the model ends."""
_TOOLS = ("avr-gcc", "avr-objcopy", "avr-size", "make")


def missing() -> list[str]:
    """What this machine lacks for the processor-in-the-loop runs (empty: nothing).

    Returns
    -------
    list of str
        The missing tools and libraries.
    """
    gone = [t for t in _TOOLS if shutil.which(t) is None]
    if not (FIRMWARE / "main.c").is_file():
        gone.append(f"the firmware's sources ({FIRMWARE})")
    if not Path("/usr/include/simavr/sim_avr.h").is_file():
        gone.append("libsimavr-dev")
    if jit.compiler() is None:
        gone.append("a C compiler")
    return gone


def _value(name: str) -> float:
    return float(artifacts.robot()["values"][name]["value"])


def _state_names() -> tuple[str, ...]:
    n = artifacts.wheel_count()
    return (*artifacts.state_order("omip"), "psi", "psidot", *(f"s{k + 1}" for k in range(n)))


@artifacts.cached
def plant_function() -> ca.Function:
    """The virtual robot over ``h`` seconds at constant duty cycles (one RK4 step).

    Returns
    -------
    casadi.Function
        ``(q, duty, P, h) -> (q_next, volts)``: ``q`` the 3-D state, the heading and its rate,
        then each rim's travel [m]; ``volts`` the potentiometers' and the gyro's voltages at
        ``q_next`` (no noise). ``P`` is the loop's parameter vector, then the potentiometers'
        bias [rad], the gyro's zero [V] and its sensitivity [V s/rad].
    """
    spec = LoopSpec("coupled", "lqr")
    order = artifacts.state_order("closed_loop")
    mech = len(artifacts.state_order("omip"))
    n = artifacts.wheel_count()
    nq = mech + 2 + n
    layout = param_layout()
    q, duty = ca.SX.sym("q", nq), ca.SX.sym("duty", n)
    P, h = ca.SX.sym("P", layout.size + 3), ca.SX.sym("h")
    Pm, bias, gzero, gsens = P[:layout.size], P[layout.size], P[layout.size + 1], P[-1]

    def closed(x: ca.SX) -> ca.SX:
        values = {nm: x[j] for j, nm in enumerate(artifacts.state_order("omip"))}
        values.update(psi=x[mech], psidot=x[mech + 1])
        return ca.vertcat(*(values.get(nm, ca.SX(0)) for nm in order))

    def f(x: ca.SX) -> ca.SX:
        z = closed(x)
        i = {nm: j for j, nm in enumerate(order)}
        v = ca.vertcat(z[i["xdot"]], z[i["ydot"]])
        fw = artifacts.function("motor_force")(duty, v, z[i["psi"]], z[i["psidot"]],
                                               Pm[layout["motor"]]) * Pm[layout["wheel_gain"]]
        applied, _, psiddot = spec.platform(fw, z, Pm)
        rims = spec.wheel_speeds(z, Pm) * Pm[layout.index("motor", "r_w")]
        return ca.vertcat(x[mech // 2:mech], spec.acceleration(z, applied, Pm), x[mech + 1],
                          psiddot, rims)

    k1 = f(q)
    k2 = f(q + h / 2 * k1)
    k3 = f(q + h / 2 * k2)
    k4 = f(q + h * k3)
    nxt = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    span, v_min, v_max = travel(), _value("sensor.v_min"), _value("sensor.v_max")
    names = artifacts.state_order("omip")

    def pot(angle: ca.SX) -> ca.SX:  # Eq. 46 inverted, as the virtual experiment's sensor
        return v_min + (angle + bias + span / 2) * (v_max - v_min) / span

    volts = ca.vertcat(pot(nxt[names.index("alpha")]), pot(nxt[names.index("beta")]),
                       gzero + gsens * nxt[mech + 1])
    return ca.Function("omip_pil_plant", [q, duty, P, h], [nxt, volts])


def _sources(*paths: Path) -> str:
    """A comment naming every file a build reads, with its SHA-256 (the cache key covers them)."""
    lines = [f"/* {p.name} {hashlib.sha256(p.read_bytes()).hexdigest()} */" for p in paths]
    return "\n".join(lines) + "\n"


def _check_sources(*dirs: Path) -> None:
    for d in dirs:
        problem = artifacts.untrusted(d, directory=True)
        if problem:
            raise ParameterError(f"refusing to build from {d}: it {problem}")


@artifacts.cached
def _chip_library() -> ctypes.CDLL:
    fun = plant_function()
    driver = "#define OMIP_PIL_CHIP 1\n" + Path(__file__).with_name("pil.c").read_text()
    lib = jit.step_driver(fun, "_pil", driver, link=((), ("-lsimavr",)),
                          NQ=fun.size1_in(0), NW=fun.size1_in(1))
    if lib is None:
        raise ParameterError("cannot compile the co-simulation against libsimavr")
    lib.omip_pil_run.restype = ctypes.c_int
    return lib


@artifacts.cached
def _sil_library(gen: Path, variant: str, law: str) -> ctypes.CDLL:
    fun = plant_function()
    _check_sources(gen, FIRMWARE)
    controller = gen / ("omip_fixed.c" if variant == "fixed" else "omip_controller.c")
    files = [FIRMWARE / "omip_fw.c", controller]
    headers = [*sorted(gen.glob("*.h")), FIRMWARE / "omip_fw.h"]
    flags = ("-DOMIP_SINGLE", f"-DOMIP_FW_LAW=OMIP_LAW_{law.upper()}", f"-I{FIRMWARE}",
             f"-I{gen}", *(("-DOMIP_FW_FLOAT",) if variant == "float" else ()))
    driver = _sources(*files, *headers) + Path(__file__).with_name("pil.c").read_text()
    lib = jit.step_driver(fun, f"_sil_{variant}_{law}", driver,
                          link=(flags, tuple(str(p) for p in files)),
                          NQ=fun.size1_in(0), NW=fun.size1_in(1))
    if lib is None:
        raise ParameterError("cannot compile the firmware's core for software in the loop")
    lib.omip_sil_run.restype = ctypes.c_int
    return lib


def build_firmware(out: Path, *, variant: str = "fixed", law: str = "lqr",
                   slow_cycles: int = 0, gen: Path | None = None,
                   source: Path = FIRMWARE) -> Path:
    """Build the reference firmware with its Makefile; the ELF file.

    Parameters
    ----------
    out : pathlib.Path
        The build directory (created; private to the caller).
    variant : str, optional
        One of :data:`VARIANTS`.
    law : str, optional
        One of :data:`LAWS`.
    slow_cycles : int, optional
        Cycles of delay after the controller (the overrun test), at least 0.
    gen : pathlib.Path, optional
        The generated C tree (default: the active tree's ``c/``).
    source : pathlib.Path, optional
        The firmware's sources (default :data:`FIRMWARE`).

    Returns
    -------
    pathlib.Path
        ``out/omip_fw.elf``.
    """
    if variant not in VARIANTS:
        raise ParameterError(f"variant = {variant!r} is not one of {', '.join(VARIANTS)}")
    if law not in LAWS:
        raise ParameterError(f"law = {law!r} is not one of {', '.join(LAWS)}")
    if isinstance(slow_cycles, bool) or not isinstance(slow_cycles, int) or slow_cycles < 0:
        raise ParameterError(f"slow_cycles = {slow_cycles!r} is out of range; allowed "
                             "integers >= 0")
    gen = (gen or artifacts.generated_dir() / "c").resolve()
    _check_sources(gen, source)
    proc = subprocess.run(["make", "-s", "-C", str(source), f"GEN={gen}", f"OUT={out}",
                           f"VARIANT={variant}", f"LAW={law}", f"SLOW_CYCLES={slow_cycles}"],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        said = [ln.split("#error", 1)[1].strip().strip('"') for ln in proc.stderr.splitlines()
                if "error: #error" in ln]  # the board's own refusals, each once
        raise ParameterError("the firmware did not build: "
                             + ("; ".join(dict.fromkeys(said)) or proc.stderr.strip()[-400:]))
    return out / "omip_fw.elf"


def _digest(*dirs: Path) -> str:
    """The SHA-256 of every file a firmware build reads (a changed source builds again)."""
    h = hashlib.sha256()
    for d in dirs:
        for path in sorted(d.iterdir()):
            if path.is_file():
                h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


_BUILDS: dict[tuple, Path] = {}


def _image(variant: str, law: str, slow_cycles: int, digest: str) -> Path:
    """The firmware built once per process and sources, in a private temporary directory."""
    key = (variant, law, slow_cycles, digest)
    if key not in _BUILDS or not _BUILDS[key].is_file():
        out = Path(tempfile.mkdtemp(prefix="omip-pil-"))  # 0700, ours; removed at exit
        atexit.register(shutil.rmtree, out, ignore_errors=True)
        _BUILDS[key] = build_firmware(out, variant=variant, law=law, slow_cycles=slow_cycles)
    return _BUILDS[key]


@dataclass(frozen=True)
class PilRun:
    """A processor-in-the-loop (or software-in-the-loop) run.

    Attributes
    ----------
    t : numpy.ndarray
        The periods' starts [s].
    q : dict of str to numpy.ndarray
        The robot's state at each period's start (the 3-D state, ``psi``, ``psidot``, the
        rims' travels ``s1 ...``).
    duty : numpy.ndarray
        ``(periods, n)``: the duty cycles acting at each period's start.
    frames : dict of str to numpy.ndarray
        The firmware's telemetry, one entry per frame: the first sample's (what
        ``omip_fw_init`` read), then one per period: ``status``, ``step_cycles``,
        ``work_cycles`` (PIL only), ``adc`` ``(m, 3)``, ``counts`` (mod 2^16) and ``pwm``
        ``(m, n)``.
    starts : numpy.ndarray
        The cycle at which each period's first conversion started (PIL only).
    processor : str
        ``"ATmega328P (simavr)"`` or ``"host"``.
    rate : int
        The control rate [Hz].
    params : Params or None
        The virtual robot (the plant), for :func:`simulation`.
    initial : Initial or None
        The initial state.
    P : numpy.ndarray or None
        The plant's parameter vector.
    fell : bool
        The run ended early: the rod fell (a tilt beyond :data:`FALL`).
    variant, law : str
        The firmware's (:data:`VARIANTS`, :data:`LAWS`; for a given image, as given).
    """

    t: np.ndarray
    q: dict
    duty: np.ndarray
    frames: dict
    starts: np.ndarray
    processor: str
    rate: int
    params: Params | None = None
    initial: Initial | None = None
    P: np.ndarray | None = None
    fell: bool = False
    variant: str = "fixed"
    law: str = "lqr"

    def timing(self) -> dict:
        """The controller's cycles, the CPU load and the timer's jitter (PIL runs).

        Returns
        -------
        dict
            ``step_cycles`` and ``work_cycles`` (min, median, max), ``load`` (the largest
            period's work over the period), ``jitter_cycles`` (the largest distance of a
            period's first conversion from the grid of the first tick's), ``overrun`` (bool).
        """
        out = {}
        per = F_CPU / self.rate
        for key in ("step_cycles", "work_cycles"):
            v = self.frames.get(key)
            v = None if v is None else v[1:]  # frame 0 is the first sample's, before any step
            if v is not None and len(v):
                out[key] = {"min": int(v.min()), "median": float(np.median(v)),
                            "max": int(v.max())}
        if "work_cycles" in out:
            out["load"] = out["work_cycles"]["max"] / per
        ticks = self.starts[1:]  # the first conversion is the boot's sample, before any tick
        if len(ticks) > 1:
            k = np.arange(len(ticks))
            out["jitter_cycles"] = float(np.max(np.abs(ticks - ticks[0] - k * per)))
        out["overrun"] = bool(np.any(self.frames["status"] & STATUS_BITS["overrun"]))
        return out


_BOARD_FIELDS = ("sample_time", "adc_bits", "v_min", "v_max", "rate_tau", "delay", "motors")
"""Fields of :class:`Hardware` the firmware and its board fix (the robot file's, through
``omip_board.h``); only the noise, the bias, the seed, the virtual rod and frictions, and the
wheel-force limit vary a processor-in-the-loop run."""


def _check_hardware(hw: Hardware) -> None:
    board = Hardware()
    for name in _BOARD_FIELDS:
        if getattr(hw, name) != getattr(board, name):
            raise ParameterError(
                f"hardware {name} = {getattr(hw, name)!r}: the firmware's board fixes it at "
                f"{getattr(board, name)!r} (the robot file's, in omip_board.h); regenerate "
                "the tree with another robot file to change it")


def _configuration(duration: float, initial: Initial | None, hardware: Hardware | None,
                   law: str, fault: str, fault_time: float, latency: float,
                   params: Params | None, variant: str) -> tuple:
    if variant not in VARIANTS:
        raise ParameterError(f"variant = {variant!r} is not one of {', '.join(VARIANTS)}")
    check_named("duration", duration)
    if not (isinstance(fault_time, int | float) and math.isfinite(fault_time)
            and fault_time >= 0):
        raise ParameterError(f"fault_time = {fault_time!r} is out of range; allowed "
                             "finite values >= 0")
    if law not in LAWS:
        raise ParameterError(f"law = {law!r} is not one of {', '.join(LAWS)}")
    if fault not in FAULTS:
        raise ParameterError(f"fault = {fault!r} is not one of {', '.join(FAULTS)}")
    params = params or Params.paper()
    initial = initial or Initial.paper()
    hw = (hardware or Hardware()).resolved(params)
    _check_hardware(hw)
    rate = round(1.0 / _value("virtual.sample_time"))
    periods = round(duration * rate)
    plant = hw.plant(params)
    controller = LAWS[law]
    P = param_vector(plant, saturate=True, controller_params=params, controller=controller,
                     lqr=gains_for(controller, params), motors=True)
    P = np.concatenate([P, [hw.bias, _value("sensor.gyro_zero"),
                            _value("sensor.gyro_sensitivity")]])
    names = artifacts.state_order("omip")
    x0 = dict(zip(artifacts.state_order("closed_loop"), initial.vector(), strict=True))
    q0 = np.array([*(x0[nm] for nm in names), x0["psi"], x0["psidot"],
                   *np.zeros(artifacts.wheel_count())])
    rim = (2 * np.pi * _value("wheels.radius")
           / (4 * _value("sensor.encoder_cpr") * _value("motors.gear_ratio")))
    code = {"pot-open": 1, "stuck-adc": 2, "gyro-rail": 3}.get(fault, 0)
    cfg = np.array([F_CPU, SLICE, rate, _value("sensor.adc_vref"), rim, latency, code,
                    fault_time, names.index("alpha"), names.index("beta"), FALL])
    rng = np.random.default_rng(hw.seed)
    noise = np.concatenate([hw.noise_v * rng.standard_normal((periods, 2)),
                            np.zeros((periods, 1))], axis=1).ravel()
    return periods, rate, P, cfg, q0, noise, plant, initial


def _ptr(a: np.ndarray, kind=ctypes.c_double):
    return a.ctypes.data_as(ctypes.POINTER(kind))


def _result(trace: np.ndarray, rate: int, frames: dict, starts: np.ndarray,
            processor: str, scenario: tuple, fell: bool, firmware: tuple[str, str]) -> PilRun:
    names = _state_names()
    nq = len(names)
    t = np.arange(trace.shape[0]) / rate
    return PilRun(t, {nm: trace[:, j] for j, nm in enumerate(names)}, trace[:, nq:], frames,
                  starts, processor, rate, *scenario, fell, *firmware)


def _frame_size(n: int) -> int:
    """A telemetry frame's bytes with ``n`` motors (``OMIP_FW_FRAME`` of ``main.c``)."""
    return 14 + 4 * n


def parse_frames(data: bytes, n: int) -> dict:
    """The telemetry frames in the firmware's UART bytes (``firmware/avr/main.c``).

    Parameters
    ----------
    data : bytes
        What the firmware sent.
    n : int
        Its motors.

    Returns
    -------
    dict
        As :attr:`PilRun.frames`; a frame whose checksum fails is skipped.
    """
    size = _frame_size(n)
    rows, i = [], 0
    while i + size <= len(data):
        frame = data[i:i + size]
        if frame[0] != 0xA5 or sum(frame[:-1]) % 256 != frame[-1]:
            i += 1
            continue
        rows.append(frame)
        i += size
    arr = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(-1, size)

    def u16(col: int) -> np.ndarray:
        return arr[:, col].astype(np.int64) | (arr[:, col + 1].astype(np.int64) << 8)

    def s16(col: int) -> np.ndarray:
        v = u16(col)
        return np.where(v >= 32768, v - 65536, v)

    return {"status": arr[:, 2].astype(np.int64), "step_cycles": 8 * u16(3),
            "work_cycles": 8 * u16(5), "adc": np.stack([u16(7 + 2 * c) for c in range(3)], 1),
            "counts": np.stack([s16(13 + 2 * k) for k in range(n)], 1),
            "pwm": np.stack([s16(13 + 2 * n + 2 * k) for k in range(n)], 1)}


def run_pil(duration: float = 20.0, initial: Initial | None = None, *,
            variant: str = "fixed", law: str = "lqr", fault: str = "none",
            fault_time: float = 1.0, hardware: Hardware | None = None,
            params: Params | None = None, elf: Path | None = None) -> PilRun:
    """Run the firmware on the simulated ATmega328P against the virtual robot.

    Parameters
    ----------
    duration : float, optional
        Simulated time [s].
    initial : Initial, optional
        The initial state (default: the paper's Table 2).
    variant, law : str, optional
        The firmware's (:data:`VARIANTS`, :data:`LAWS`); ignored with ``elf``.
    fault : str, optional
        One of :data:`FAULTS`, from ``fault_time`` [s] on (``overrun``: from the start).
    fault_time : float, optional
        When the fault on the wire begins [s].
    hardware : Hardware, optional
        The virtual robot's (its noise, bias, frictions; the default :class:`Hardware`).
    params : Params, optional
        The nominal robot (default Table 1).
    elf : pathlib.Path, optional
        A firmware image to run instead of building one.

    Returns
    -------
    PilRun
        The run.
    """
    gone = missing()
    if gone:
        raise ParameterError("processor in the loop needs " + ", ".join(gone))
    periods, rate, P, cfg, q0, noise, plant, initial = _configuration(
        duration, initial, hardware, law, fault, fault_time, 0.0, params, variant)
    n = artifacts.wheel_count()
    image = elf or _image(variant, law, F_CPU // rate if fault == "overrun" else 0,
                          _digest((artifacts.generated_dir() / "c").resolve(), FIRMWARE))
    lib = _chip_library()
    trace = np.zeros((periods, len(q0) + n))
    cap = periods * _frame_size(n) + 4096
    uart = np.zeros(cap, dtype=np.uint8)
    starts = np.zeros(periods + 16)
    n_uart, n_starts = ctypes.c_long(cap), ctypes.c_long(len(starts))
    done = ctypes.c_long(0)
    status = lib.omip_pil_run(str(image).encode(), _ptr(P), _ptr(cfg), _ptr(q0),
                              _ptr(noise), ctypes.c_long(periods), _ptr(trace),
                              _ptr(uart, ctypes.c_uint8), ctypes.byref(n_uart),
                              _ptr(starts), ctypes.byref(n_starts), ctypes.byref(done))
    trace = trace[:done.value]
    if status not in (0, 5):
        raise ParameterError(f"the co-simulation failed (status {status})")
    frames = parse_frames(uart[:n_uart.value].tobytes(), n)
    return _result(trace, rate, frames, starts[:n_starts.value], "ATmega328P (simavr)",
                   (plant, initial, P), status == 5, (variant, law))


def unwrapped(counts: np.ndarray) -> np.ndarray:
    """Counts sent mod 2^16, unwrapped (each step between two frames under 2^15 edges).

    Parameters
    ----------
    counts : numpy.ndarray
        ``(m, n)`` signed 16-bit counts.

    Returns
    -------
    numpy.ndarray
        ``(m, n)`` int64, the first row as sent.
    """
    steps = (np.diff(counts, axis=0) + 32768) % 65536 - 32768
    return np.vstack([counts[:1], counts[:1] + np.cumsum(steps, axis=0)]).astype(np.int64)


def replay(run: PilRun) -> dict:
    """The firmware's core on this computer over a chip's recorded inputs.

    Parameters
    ----------
    run : PilRun
        A :func:`run_pil` run (its telemetry: the first sample's frame, then every period's),
        replayed through its own variant and law.

    Returns
    -------
    dict
        ``status`` ``(m,)`` and ``pwm`` ``(m, n)`` the host computed, frame by frame.
    """
    if run.processor == "host":
        raise ParameterError("replay: the run is the host's own; replay a chip's (run_pil)")
    n = artifacts.wheel_count()
    rows = np.ascontiguousarray(np.hstack([run.frames["adc"], unwrapped(run.frames["counts"])]),
                                dtype=np.int32)
    out = np.zeros((rows.shape[0], 1 + n), dtype=np.int16)
    states = np.zeros((rows.shape[0], 10), dtype=np.int64)
    lib = _sil_library((artifacts.generated_dir() / "c").resolve(), run.variant, run.law)
    lib.omip_fw_replay(_ptr(rows, ctypes.c_int32), ctypes.c_long(rows.shape[0]),
                       _ptr(out, ctypes.c_int16), _ptr(states, ctypes.c_int64))
    return {"status": out[:, 0].astype(np.int64), "pwm": out[:, 1:].astype(np.int64),
            "state": states}


FIRMWARE_STATE = ("alpha", "alphadot", "beta", "betadot", "psi", "psidot", "x", "y", "xdot",
                  "ydot")
"""The measured state the firmware's controller acts on (``omip_fw_state``), Q32 each."""


@artifacts.cached
def _exact_duty_function() -> ca.Function:
    spec = LoopSpec("coupled", "lqr")
    order = artifacts.state_order("closed_loop")
    m = ca.SX.sym("m", len(FIRMWARE_STATE))
    P = ca.SX.sym("P", param_layout().size)
    value = dict(zip(FIRMWARE_STATE, ca.vertsplit(m), strict=True))
    z = ca.vertcat(*(value.get(nm, ca.SX(0)) for nm in order))
    force, _, _ = spec.control(z, ca.vertcat(value["alpha"], value["beta"]),
                               ca.vertcat(value["alphadot"], value["betadot"]), P)
    fw, _ = spec.allocate(force, z, P)
    duty, _ = spec.duty(fw, z, P)
    return ca.Function("omip_exact_lqr_duty", [m, P], [duty])


def exact_duty(run: PilRun, params: Params | None = None) -> dict:
    """The LQR's exact duty cycles at the inputs the firmware's controller saw, period by period.

    The firmware's core on this computer over the chip's recorded inputs (:func:`replay`)
    gives the measured state of every period; rounded into ``omip_fixed.h``'s input formats
    as the core does, it goes through the loop's double-precision LQR, allocation and duty
    cycles (:class:`omip.model.loop.LoopSpec`, the same generated functions as the virtual
    experiment). ``omip_fixed.h`` bounds each duty cycle's distance from that exact value for
    every input in range; the compare value rounds it to 1/255 (half a step).

    Parameters
    ----------
    run : PilRun
        A :func:`run_pil` run of the fixed-point LQR firmware.
    params : Params, optional
        The nominal robot (default Table 1).

    Returns
    -------
    dict
        ``exact`` ``(m, n)`` the exact duty cycles (frame 0's row zero), ``chip`` the chip's
        (compare values over 255), ``bound`` ``(n,)`` the fixed point's bound plus half a
        compare step, and ``active`` ``(m,)``: the frames with no latched fault.
    """
    if (run.variant, run.law) != ("fixed", "lqr"):
        raise ParameterError(f"exact_duty: the bound is the fixed-point LQR's; the run is "
                             f"{run.variant} {run.law}")
    params = params or Params.paper()
    fixed = json.loads(artifacts.text("c/omip_fixed.json"))
    inputs = fixed["lqr"]["inputs"]
    again = replay(run)
    scale = []
    for nm in FIRMWARE_STATE:
        shift = 32 - int(inputs[nm]["frac"])
        scale.append(shift)
    q = again["state"]
    rounded = np.stack([((q[:, j] + (1 << (s - 1))) >> s) / 2.0 ** (32 - s)
                        for j, s in enumerate(scale)], axis=1)
    P = param_vector(params, saturate=True, controller="lqr", lqr=gains_for("lqr", params),
                     motors=True)
    fun = _exact_duty_function()
    exact = np.asarray(fun.map(rounded.shape[0])(rounded.T, P)).T
    exact[0] = 0.0
    n = artifacts.wheel_count()
    bound = np.array([fixed["lqr"]["outputs"][f"duty[{k}]"]["bound"] for k in range(n)])
    active = (run.frames["status"] & FAULT_MASK) == 0
    active[0] = False
    return {"exact": exact, "chip": run.frames["pwm"] / 255.0, "bound": bound + 0.5 / 255,
            "active": active}


ANGLE_TOLERANCE = 0.1
"""The largest distance [rad] between a chip's and the host's tilts, the back-to-back check's.

Measured, not derived: the per-period computation is the same integers on both (checked
exactly by :func:`replay`, the derived part: a distance of zero), so the tilts part only by
timing: on the chip a period's inputs are converted over about 0.3 ms after its tick and its
compare values act a period's work later (about 3.5 ms), while the host samples at the tick
and acts after the latency it is given. Run with the chip's median work as that latency,
the two runs part by at most 0.026 rad (the paper's robot) and 0.064 rad (the four-wheel
robot) over the recovery from Table 2's tilt; a wrong pin, reference or interrupt parts them
by far more, or ends a run (``tests/omip/run/test_pil.py``)."""


def agree(chip: PilRun, host: PilRun) -> dict:
    """The back-to-back check of a chip's run against the host's same scenario.

    Parameters
    ----------
    chip : PilRun
        A :func:`run_pil` run.
    host : PilRun
        :func:`run_sil`'s run of the same scenario and firmware.

    Returns
    -------
    dict
        ``frames`` (the chip sent a frame every period), ``replay`` (the host's core gave the
        chip's status and compare values, bit for bit, from the chip's inputs),
        ``angle_difference`` [rad] (the largest between the two runs' tilts over the periods
        both ran; a run that fell ends early, which ``frames`` reports), ``ok`` (all three:
        the difference within :data:`ANGLE_TOLERANCE`).
    """
    if (chip.variant, chip.law) != (host.variant, host.law):
        raise ParameterError(f"agree: the chip ran {chip.variant} {chip.law}, the host "
                             f"{host.variant} {host.law}")
    periods = len(chip.t)
    frames = len(chip.frames["status"]) >= periods and periods == len(host.t)
    again = replay(chip)
    same = bool(np.array_equal(again["pwm"], chip.frames["pwm"])
                and np.array_equal(again["status"], chip.frames["status"]))
    m = min(periods, len(host.t))
    diff = float(max(np.max(np.abs(chip.q[nm][:m] - host.q[nm][:m]), initial=np.inf if m == 0
                            else 0.0) for nm in ("alpha", "beta")))
    return {"frames": bool(frames), "replay": same, "angle_difference": diff,
            "ok": bool(frames and same and diff <= ANGLE_TOLERANCE)}


@artifacts.cached
def _signal_function() -> ca.Function:
    spec = LoopSpec("coupled", "lqr")
    order = artifacts.state_order("closed_loop")
    layout = param_layout()
    z, P = ca.SX.sym("z", len(order)), ca.SX.sym("P", layout.size)
    duty = ca.SX.sym("duty", artifacts.wheel_count())
    i = {nm: j for j, nm in enumerate(order)}
    fw = artifacts.function("motor_force")(duty, ca.vertcat(z[i["xdot"]], z[i["ydot"]]),
                                           z[i["psi"]], z[i["psidot"]],
                                           P[layout["motor"]]) * P[layout["wheel_gain"]]
    applied, nz, _ = spec.platform(fw, z, P)
    return ca.Function("omip_pil_signals", [z, duty, P], [ca.vertcat(applied, fw, nz)])


def simulation(run: PilRun) -> Simulation:
    """A chip's run as the virtual experiment's :class:`~omip.run.simulation.Simulation`.

    The states are the robot's (the LQR's and the outer loop's estimates held at the known
    ``l``); the signals are what the wheels gave at each period's start (``motor_force`` at
    the chip's duty cycles), the net force and moment, the firmware's saturation flag, and as
    the errors the firmware's measured tilts and rates (:func:`replay`), the virtual
    experiment's convention for the LQR; ``alpha_m`` and ``beta_m`` are the measured tilts.
    So :func:`omip.run_metrics` and the figures read it as any run.

    Parameters
    ----------
    run : PilRun
        A :func:`run_pil` run.

    Returns
    -------
    Simulation
        The run on its periods' grid.
    """
    order = artifacts.state_order("closed_loop")
    m = len(run.t)
    values = {**run.q, "lhat_x": np.full(m, run.params.l), "lhat_y": np.full(m, run.params.l)}
    states = np.vstack([values.get(nm, np.zeros(m)) for nm in order])
    sig = np.asarray(_signal_function().map(m)(states, run.duty.T, run.P[:param_layout().size]))
    measured = replay(run)["state"][:m] / 2.0**32
    frames = min(m, len(run.frames["status"]))
    saturated = np.zeros(m)
    saturated[:frames] = (run.frames["status"][:frames] & STATUS_BITS["saturated"]) > 0
    cols = {nm: measured[:, FIRMWARE_STATE.index(nm)] for nm in FIRMWARE_STATE}
    n = artifacts.wheel_count()
    rows = [sig[0], sig[1], *sig[2:2 + n], sig[2 + n], saturated, cols["alpha"],
            cols["alphadot"], cols["beta"], cols["betadot"], cols["alpha"], cols["beta"]]
    return assemble(run.t, states, np.vstack(rows), (*signals(), "alpha_m", "beta_m"), m - 1,
                    1 if run.fell else 0, params=run.params, initial=run.initial, plant="pil",
                    controller="lqr", meta={"processor": run.processor, "rate": run.rate})


def run_sil(duration: float = 20.0, initial: Initial | None = None, *,
            variant: str = "fixed", law: str = "lqr", latency: float = 0.0,
            fault: str = "none", fault_time: float = 1.0, hardware: Hardware | None = None,
            params: Params | None = None) -> PilRun:
    """The same scenario with the firmware's core compiled for this computer.

    Parameters
    ----------
    duration, initial, variant, law, fault, fault_time, hardware, params
        As :func:`run_pil` (``overrun`` has no meaning here and is refused).
    latency : float, optional
        Seconds from a period's start to its compare values acting, in [0, period).

    Returns
    -------
    PilRun
        The run; ``frames`` has ``status``, ``adc``, ``counts``, ``pwm``.
    """
    if fault == "overrun":
        raise ParameterError("fault = 'overrun' needs the chip (run_pil)")
    periods, rate, P, cfg, q0, noise, plant, initial = _configuration(
        duration, initial, hardware, law, fault, fault_time, latency, params, variant)
    if not 0.0 <= latency < 1.0 / rate:
        raise ParameterError(f"latency = {latency!r} is out of range; allowed [0, {1 / rate:g})")
    n = artifacts.wheel_count()
    lib = _sil_library((artifacts.generated_dir() / "c").resolve(), variant, law)
    trace = np.zeros((periods, len(q0) + n))
    raw = np.zeros((periods, 4 + 2 * n), dtype=np.int16)
    done = ctypes.c_long(0)
    status = lib.omip_sil_run(_ptr(P), _ptr(cfg), _ptr(q0), _ptr(noise), ctypes.c_long(periods),
                              _ptr(trace), _ptr(raw, ctypes.c_int16), ctypes.byref(done))
    trace, raw = trace[:done.value], raw[:done.value]
    if status not in (0, 5):
        raise ParameterError(f"the software-in-the-loop run failed (status {status})")
    frames = {"status": raw[:, 0].astype(np.int64), "adc": raw[:, 1:4].astype(np.int64),
              "counts": raw[:, 4:4 + n].astype(np.int64), "pwm": raw[:, 4 + n:].astype(np.int64)}
    return _result(trace, rate, frames, np.zeros(0), "host", (plant, initial, P), status == 5,
                   (variant, law))
