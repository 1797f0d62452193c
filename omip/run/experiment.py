"""A virtual experiment: the paper's controller on a plant closer to the real robot.

Differences from the paper's simulation, each from the robot's file (``[sensor]`` and
``[virtual]``, with documented defaults where the file is silent):

- plant: the coupled 3-D rod, with the virtual robot's rod inertia ``I``, joint friction
  ``c`` and platform friction ``k`` (the paper's robot file: a uniform rod of length 2 l and a
  little friction);
- sensor: Eqs. 46-47, potentiometers of the robot's travel read by an ``adc_bits`` ADC over
  ``[v_min, v_max]``, with Gaussian voltage noise and an angle bias; the rates come from a
  filtered backward difference of the measured angles;
- control at a fixed sample rate with zero-order hold, l^ updated by forward Euler as
  firmware would, an optional one-sample delay, and wheel forces saturated at ``force_max``.

The whole run is one CasADi ``mapaccum`` over the samples, with the plant integrated by RK4
substeps inside each sample.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import casadi as ca
import numpy as np

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params, check_named
from omip.model.controllers import NMPC
from omip.model.designs import gains_for
from omip.model.integrate import all_finite
from omip.model.layout import param_layout, param_vector, signals
from omip.model.loop import LoopSpec
from omip.run.simulation import Simulation, assemble

__all__ = ["EXTERNAL", "HARDWARE_SIGNALS", "TRACKING", "Hardware", "reference_names",
           "run_experiment", "sample_function", "sample_state", "travel"]


HARDWARE_FIELDS = {"sample_time": "virtual.sample_time", "adc_bits": "sensor.adc_bits",
                   "v_min": "sensor.v_min", "v_max": "sensor.v_max",
                   "noise_v": "virtual.noise_v", "bias": "virtual.bias",
                   "rate_tau": "virtual.rate_tau", "delay": "virtual.delay",
                   "rod_inertia": "virtual.I", "joint_friction": "virtual.c",
                   "platform_friction": "virtual.k"}
"""Fields of :class:`Hardware` whose default is the robot's value (``[sensor]`` and
``[virtual]`` of its file, through the manifest)."""

_RANGE = {"v_min": "v_pot", "v_max": "v_pot", "rod_inertia": "I", "joint_friction": "c",
          "platform_friction": "k"}
_INTEGERS = {"substeps": (1, 100), "adc_bits": None, "delay": None}


@dataclass(frozen=True)
class Hardware:
    """Hardware of the virtual robot (see the module docstring).

    A field left at ``None`` takes the robot's value: its file's ``[sensor]`` and
    ``[virtual]`` sections (:data:`HARDWARE_FIELDS`), each with its documented default.

    Attributes
    ----------
    sample_time : float or None
        Control period [s] (range: :func:`omip.range_text`).
    substeps : int
        RK4 steps of the plant per control period, in [1, 100].
    adc_bits : int or None
        ADC resolution.
    v_min, v_max : float or None
        Potentiometer voltages at the ends of its travel [V], v_min < v_max.
    noise_v : float or None
        Standard deviation of the voltage noise [V].
    bias : float or None
        Angle bias of both sensors [rad].
    rate_tau : float or None
        Time constant of the rate filter [s].
    delay : int or None
        Samples of command delay, 0 or 1.
    force_max : float or None
        Wheel force saturation [N]; None: the robot's (``Params.force_max``).
    rod_inertia, joint_friction, platform_friction : float or None
        The virtual plant's ``I`` [kg m^2], ``c`` [N m s/rad] and ``k`` [N s/m].
    seed : int
        Seed of the noise sequence.
    motors : bool
        Drive the wheels through the robot's DC motors with current-controlled drivers: each
        wheel gives its force unless the supply voltage cannot overcome the back-EMF at the
        wheel's speed (the constants are the robot's, ``Params``). False: ideal force
        sources.
    """

    sample_time: float | None = None
    substeps: int = 10
    adc_bits: int | None = None
    v_min: float | None = None
    v_max: float | None = None
    noise_v: float | None = None
    bias: float | None = None
    rate_tau: float | None = None
    delay: int | None = None
    force_max: float | None = None
    rod_inertia: float | None = None
    joint_friction: float | None = None
    platform_friction: float | None = None
    seed: int = 1
    motors: bool = True

    def __post_init__(self) -> None:
        values = artifacts.robot()["values"]
        for name, path in HARDWARE_FIELDS.items():
            if getattr(self, name) is None:
                value = values[path]["value"]
                object.__setattr__(self, name, int(value) if name in _INTEGERS else value)
        for name, fixed in _INTEGERS.items():
            v = getattr(self, name)
            low, high = fixed or (artifacts.ranges()[name]["low"],
                                  artifacts.ranges()[name]["high"])
            if not isinstance(v, int) or isinstance(v, bool) or not int(low) <= v <= int(high):
                raise ParameterError(f"{name} = {v!r} is out of range; allowed integers in "
                                     f"[{low}, {high}]")
        for name in ("sample_time", "v_min", "v_max", "noise_v", "bias", "rate_tau",
                     "rod_inertia", "joint_friction", "platform_friction"):
            object.__setattr__(self, name, check_named(name, getattr(self, name),
                                                       key=_RANGE.get(name)))
        if self.v_max <= self.v_min:
            high = artifacts.ranges()["v_pot"]["high"]
            raise ParameterError(f"v_max = {self.v_max!r} is out of range; allowed (v_min = "
                                 f"{self.v_min:g}, {high}]")
        if self.force_max is not None:
            object.__setattr__(self, "force_max", check_named("force_max", self.force_max))

    @classmethod
    def ideal(cls, force_max: float | None = None) -> Hardware:
        """No noise, bias or delay, the model's rod and frictions, no motors, a 16-bit ADC.

        Parameters
        ----------
        force_max : float, optional
            The wheels' saturation [N] (default: the robot's).

        Returns
        -------
        Hardware
            The hardware.
        """
        model = artifacts.robot()["values"]
        return cls(adc_bits=16, noise_v=0.0, bias=0.0, delay=0, force_max=force_max,
                   rod_inertia=model["rod.I"]["value"], joint_friction=model["rod.c"]["value"],
                   platform_friction=model["platform.k"]["value"], motors=False)

    def vector(self) -> list[float]:
        """The sensor and actuator entries of the sampled loop, in :data:`HARDWARE_SIGNALS`.

        Returns
        -------
        list of float
            ``v_min, v_max``, the ADC's top code ``2**adc_bits - 1``, ``bias``,
            ``rate_tau`` and ``delay``.
        """
        values = {"v_min": self.v_min, "v_max": self.v_max, "levels": 2.0**self.adc_bits - 1,
                  "bias": self.bias, "rate_tau": self.rate_tau, "delay": float(self.delay)}
        return [values[name] for name in HARDWARE_SIGNALS]

    def resolution(self) -> float:
        """One step of the ADC as an angle [rad]: the travel over ``2**adc_bits - 1``.

        Returns
        -------
        float
            The angle of one code.
        """
        return travel() / (2.0**self.adc_bits - 1)

    def resolved(self, params: Params) -> Hardware:
        """The hardware with its wheel-force limit set: its own, or the robot's ``params``.

        Parameters
        ----------
        params : Params
            The nominal robot (its ``force_max``).

        Returns
        -------
        Hardware
            The same hardware, ``force_max`` a number.
        """
        return self if self.force_max is not None else replace(self,
                                                                force_max=params.force_max)

    def plant(self, params: Params) -> Params:
        """The virtual robot: ``params`` with the virtual rod's inertia and the frictions.

        Parameters
        ----------
        params : Params
            The nominal robot (the model the controller is designed on).

        Returns
        -------
        Params
            The plant: ``I``, ``c``, ``k`` of this hardware and its ``force_max`` if set.
        """
        return params.with_(I=self.rod_inertia, c=self.joint_friction,
                            k=self.platform_friction,
                            force_max=self.force_max or params.force_max)


def travel() -> float:
    """The potentiometers' travel [rad], the robot's (``[sensor] travel_deg``).

    Returns
    -------
    float
        The angle between the end stops.
    """
    return math.radians(artifacts.robot()["values"]["sensor.travel_deg"]["value"])


EXTERNAL = "external"
"""The controller name of :func:`sample_function` whose command is an input."""

HARDWARE_SIGNALS = ("v_min", "v_max", "levels", "bias", "rate_tau", "delay")
"""The entries of the hardware vector ``H`` of :func:`sample_function`, in order."""


def reference_names() -> tuple[str, ...]:
    """The entries of a sampled reference: the 3-D state to follow, then the feed-forward force.

    Returns
    -------
    tuple of str
        ``state_order('omip')`` (the lean included) and ``F_x, F_y``.
    """
    return (*artifacts.state_order("omip"), "F_x", "F_y")

TRACKING = ("backstepping-outer", "lqr")
"""The continuous-law controllers that can follow a reference path (besides the NMPC)."""


def _sense(w: ca.SX, H: ca.SX, noise: ca.SX, ts: float) -> tuple[ca.SX, ca.SX]:
    """The measured angles and their filtered backward-difference rates."""
    order = artifacts.state_order("closed_loop")
    n = len(order)
    last, rate = w[n:n + 2], w[n + 2:n + 4]
    angles = ca.vertcat(w[order.index("alpha")], w[order.index("beta")])
    meas = ca.vertcat(*(_measure(angles[k], noise[k], H) for k in (0, 1)))
    filt = ts / (_h(H, "rate_tau") + ts)
    return meas, rate + filt * ((meas - last) / ts - rate)


def _decide(spec: LoopSpec, external: bool, reference: bool, z: ca.SX, meas: ca.SX,
            rates: ca.SX, P: ca.SX) -> tuple[list, ca.SX, dict, ca.SX]:
    """The sample's command: the extra inputs, the force, the controller states' rates, errors.

    External: the command is the input (:mod:`omip.model.nmpc`) and no controller state moves; the
    errors are the measured angles and rates, as LQR's.
    """
    if external:
        force = ca.SX.sym("command", 2)
        order = artifacts.state_order("closed_loop")
        rates_c = {nm: ca.SX(0) for nm in order[len(artifacts.state_order("omip")):]
                   if nm not in ("psi", "psidot")}
        return [force], force, rates_c, ca.vertcat(meas[0], rates[0], meas[1], rates[1])
    if reference:
        r = ca.SX.sym("reference", len(reference_names()))
        return [r], *_tracking_control(spec, z, meas, rates, P, r)
    return [], *spec.control(z, meas, rates, P)


def _tracking_control(spec: LoopSpec, z: ca.SX, angles: ca.SX, rates: ca.SX, P: ca.SX,
                      r: ca.SX) -> tuple[ca.SX, dict, ca.SX]:
    """The controller on the errors from the reference ``r`` (:func:`reference_names`).

    LQR: ``F = F_ff - K (s - s_ref)``, every state against the reference (the lean and the
    feed-forward force included). The outer platform loop: its position and velocity
    feedback acts on the errors from the path; the inner backstepping loop is untouched and
    there is no feed-forward (the loop was designed as a regulator).
    """
    order, names = artifacts.state_order("closed_loop"), reference_names()

    def ref(*which: str) -> ca.SX:
        return ca.vertcat(*(r[names.index(nm)] for nm in which))

    moved = ("x", "y", "xdot", "ydot")
    zc = ca.vertcat(*(z[j] - ref(nm) if nm in moved else z[j] for j, nm in enumerate(order)))
    if spec.controller == "lqr":
        force, rates_c, errors = spec.control(zc, angles - ref("alpha", "beta"),
                                              rates - ref("alphadot", "betadot"), P)
        return force + ref("F_x", "F_y"), rates_c, errors
    return spec.control(zc, angles, rates, P)


def _h(H: ca.SX, name: str) -> ca.SX:
    return H[HARDWARE_SIGNALS.index(name)]


def _measure(angle: ca.SX, noise: ca.SX, H: ca.SX) -> ca.SX:
    """Angle read through the potentiometer, the ADC and Eq. 46."""
    v_min, v_max, levels, bias = (_h(H, n) for n in ("v_min", "v_max", "levels", "bias"))
    span = travel()  # the robot's, as the generated sensor_angle's
    volt = v_min + (angle + bias + span / 2) * (v_max - v_min) / span + noise
    code = ca.fmin(ca.fmax(ca.floor((volt - v_min) / (v_max - v_min) * levels + 0.5), 0), levels)
    return artifacts.function("sensor_angle")(v_min + code / levels * (v_max - v_min),
                                              v_min, v_max)


@artifacts.cached
def sample_function(controller: str, hw_key: tuple, plant: str = "coupled",
                    signals: bool = True, reference: bool = False) -> ca.Function:
    """One control period: measure, control, hold, integrate ``substeps`` RK4 steps.

    Status: 0 running, 1 envelope (fall), 2 non-finite state, 4 guard trip (non-finite
    command: the embedded library would fault and command zero).

    Parameters
    ----------
    controller : str
        One of :data:`omip.model.controllers.CONTROLLERS`, or :data:`EXTERNAL`: the command ``(F_x,
        F_y)`` is a fifth input (a controller outside the loop, :mod:`omip.model.nmpc`), and a third
        output gives what that controller sees, ``(alpha_m, beta_m, alphadot_m, betadot_m)``
        (the measurements are a function of ``w`` and ``noise`` alone).
    hw_key : tuple
        ``(sample_time, substeps)``.
    plant : str, optional
        ``"coupled"`` (the 3-D rod) or ``"decoupled"``.
    signals : bool, optional
        With False the second output is only ``(F1, F2, F3, status)`` (batch statistics).
    reference : bool, optional
        A fifth input, the sample's reference (:func:`reference_names`), for the controllers of
        :data:`TRACKING` (see :func:`_tracking_control`).

    Returns
    -------
    casadi.Function
        ``(w, P, H, noise) -> (w_next, [signals; status])``; ``H`` is :meth:`Hardware.vector`.
        :data:`EXTERNAL` adds the command as an input and the measurements as an output;
        ``reference`` adds the reference as an input.
    """
    ts, substeps = hw_key
    external = controller == EXTERNAL
    if reference and controller not in TRACKING:
        raise ParameterError(f"controller {controller!r} cannot follow a path; those that can: "
                             + ", ".join((*TRACKING, NMPC)))
    spec = LoopSpec(plant, "lqr" if external else controller)
    order = artifacts.state_order("closed_loop")
    n = len(order)
    w = ca.SX.sym("w", n + 6)  # closed-loop state, last measurement (2), rate (2), command (2)
    P, H = ca.SX.sym("P", param_layout().size), ca.SX.sym("H", len(HARDWARE_SIGNALS))
    noise = ca.SX.sym("noise", 2)
    z, held = w[:n], w[n + 4:n + 6]
    meas, rate_new = _sense(w, H, noise, ts)
    extra, force, rates_c, errors = _decide(spec, external, reference, z, meas, rate_new, P)
    delay = _h(H, "delay")
    command = ca.if_else(delay > 0, held, force)
    # the allocated forces are held over the period (zero-order hold); with motors, what
    # each can give follows the back-EMF within it
    fw_cmd, _ = spec.allocate(command, z, P)
    _, msat = spec.duty(fw_cmd, z, P)
    fw = spec.drive(fw_cmd, z, P)
    h = ts / substeps
    mech = len(artifacts.state_order("omip"))  # the closed loop starts with the 3-D state
    moving = [*range(mech), order.index("psi"), order.index("psidot")]  # and the heading
    x = ca.vertcat(*(z[j] for j in moving))

    def f(xx: ca.SX) -> ca.SX:
        zz = ca.vertcat(*(xx[moving.index(j)] if j in moving else z[j]
                          for j in range(len(order))))
        applied, _, psiddot = spec.platform(spec.drive(fw_cmd, zz, P), zz, P)
        return ca.vertcat(xx[mech // 2:mech], spec.acceleration(zz, applied, P),
                          xx[mech + 1], psiddot)

    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    _, nz, _ = spec.platform(fw, z, P)
    euler = {nm: z[j] + ts * rates_c[nm] for j, nm in enumerate(order) if nm in rates_c}
    stepped = {j: x[k] for k, j in enumerate(moving)}
    nxt_z = ca.vertcat(*(stepped[j] if j in stepped else euler[nm]  # forward Euler
                         for j, nm in enumerate(order)))
    new = ca.vertcat(nxt_z, meas, rate_new, force)
    inside = spec.within_envelope(z, P)
    finite = all_finite(new)
    command_ok = all_finite(force)
    status = ca.if_else(inside, ca.if_else(command_ok, ca.if_else(finite, 0, 2), 4), 1)
    nxt = ca.if_else(ca.logic_and(inside, ca.logic_and(command_ok, finite)), new, w)
    inputs = [w, P, H, noise, *extra]
    if not signals:
        fw = ca.if_else(all_finite(fw), fw, ca.DM.zeros(fw.numel()))
        return ca.Function("omip_sample_lean", inputs, [nxt, ca.vertcat(fw, status)])
    sig = ca.vertcat(command, fw, nz, msat, errors, meas)
    sig = ca.if_else(all_finite(sig), sig, ca.DM.zeros(sig.numel()))
    outputs = [nxt, ca.vertcat(sig, status)]
    if external:  # what the controller sees: the measured angles and the filtered rates
        outputs.append(ca.vertcat(meas, rate_new))
    return ca.Function("omip_sample", inputs, outputs)


def sample_state(initial: Initial) -> np.ndarray:
    """The sampled loop's state at t = 0.

    Parameters
    ----------
    initial : Initial
        The initial state.

    Returns
    -------
    numpy.ndarray
        The closed-loop state, then the last measurement (the true angles), the filtered
        rates (0) and the held command (0).
    """
    return np.concatenate([initial.vector(), [initial.alpha0, initial.beta0, 0, 0, 0, 0]])


@artifacts.cached
def _run_function(controller: str, hw_key: tuple, samples: int) -> ca.Function:
    return sample_function(controller, hw_key).mapaccum("omip_experiment", samples)


def run_experiment(params: Params | None = None, initial: Initial | None = None, *,
                   hardware: Hardware | None = None, controller: str = "adaptive",
                   duration: float = 20.0) -> Simulation:
    """Run the virtual experiment; the result's grid is the control samples.

    Parameters
    ----------
    params : Params, optional
        The nominal robot the controller is designed for (default Table 1); the plant is
        ``hardware.plant(params)``.
    initial : Initial, optional
        The initial state (default Table 2).
    hardware : Hardware, optional
        The assumed hardware (default :class:`Hardware`).
    controller : str, optional
        One of :data:`omip.model.controllers.CONTROLLERS`.
    duration : float, optional
        Simulated time [s].

    Returns
    -------
    Simulation
        The run; ``s`` also holds the measured angles ``alpha_m``, ``beta_m``.
    """
    params = params or Params.paper()
    initial = initial or Initial.paper()
    hw = (hardware or Hardware()).resolved(params)
    LoopSpec("coupled", controller)
    check_named("duration", duration)
    if duration < hw.sample_time:
        raise ParameterError(f"duration = {duration!r} is shorter than one control period "
                             f"(sample_time = {hw.sample_time:g} s)")
    samples = round(duration / hw.sample_time)
    run = _run_function(controller, (hw.sample_time, hw.substeps), samples + 1)
    plant = hw.plant(params)
    P = param_vector(plant, saturate=True, controller_params=params, controller=controller,
                     lqr=gains_for(controller, params), motors=hw.motors)
    H = hw.vector()
    rng = np.random.default_rng(hw.seed)
    noise = hw.noise_v * rng.standard_normal((2, samples + 1))
    w0 = sample_state(initial)
    W, Y = (np.asarray(a) for a in run(w0, P, H, noise))
    states = np.hstack([w0[:, None], W[:, :samples]])
    t = hw.sample_time * np.arange(samples + 1)
    stop = np.flatnonzero(Y[-1] != 0)
    last = int(stop[0]) if stop.size else samples
    return assemble(t, states, Y[:-1], (*signals(), "alpha_m", "beta_m"), last, int(Y[-1, last]),
                    params=plant, initial=initial, plant="virtual", controller=controller,
                    meta={"hardware": asdict(hw), "duration": duration,
                          "P": [float(v) for v in P]})
