"""omip: the runtime of Viet et al. 2012's omnidirectional mobile inverted pendulum.

Everything here runs on the generated artifacts (``generated/``: CasADi functions, the C
library, the manifest) and never imports sympy. The user-facing names:

    >>> import omip
    >>> sim = omip.simulate(omip.Params.paper(), omip.Initial.paper(), controller="adaptive")
    >>> abs(sim.final()["alpha"]) < 1e-3      # the rod is upright after 20 s
    True
    >>> sys = omip.closed_loop_iosys(omip.Params.paper(), controller="lqr")  # python-control

Parameters and the initial state (:class:`Params`, :class:`Initial`), one run
(:func:`simulate`, :class:`Simulation`), the virtual experiment (:func:`run_experiment`,
:class:`Hardware`), the paper's Section 5 again (:func:`reproduce`), the controllers side by
side (:func:`compare`, :func:`monte_carlo`, :func:`region_of_attraction`,
:func:`disk_margins`), sweeps of many runs on this machine or a Dask cluster (:func:`sweep`,
:class:`SweepSpec`), the constrained NMPC on the generated model (:class:`Nmpc`,
:class:`NmpcOptions`), sampled runs of any controller (:func:`run_sampled`), paths to follow
(:func:`track`, :class:`ReferencePath`), the robot as a moving picture (:func:`save_simulation`,
:func:`load_simulation`, :func:`animate`, :func:`filmstrip`), the robot's logs and the
parameters identified from them (:func:`read_log`, :func:`write_log`, :class:`Log`,
:func:`fit_parameters`, :class:`Fit`, :func:`identify`, and the experiment to record for
them: :func:`design_experiment`, :class:`Design`, :class:`Excitation`), the python-control systems
(:func:`plant_iosys`, :func:`controller_iosys`, :func:`closed_loop_iosys`), the reference
firmware on the simulated ATmega328P beside the same code on this computer (:func:`run_pil`,
:func:`run_sil`, :class:`PilRun`, :func:`processor_in_the_loop`), the designs
(:func:`lqr_gain`, :class:`OuterLoop`) and the lists of controllers and plants
(:data:`CONTROLLERS`, :data:`ALL_CONTROLLERS`, :data:`CONTROLLER_TABLE`, :data:`PLANTS`), and
the generated artifacts
themselves (:func:`generated_dir`, :func:`generated_function`, :func:`generated_robot`);
another robot's tree, written by ``python -m derive generate --robot FILE --out DIR``, is used
after :func:`use_generated` (``DIR``).

Names are re-exported here from the sub-packages, which read in the order data flows:
:mod:`omip.core` (artifacts, parameters, compiling), :mod:`omip.model` (controllers, the
parameter layout, the loop, designs, NMPC, paths, python-control systems, the firmware's
step), :mod:`omip.run` (one run, the virtual robot, batches, the Monte Carlo definition,
metrics), :mod:`omip.show` (figures, the animation, report text) and :mod:`omip.studies`
(claims, reproduction, comparison, robustness, sweeps, tracking, identification), with
:mod:`omip.cli` on top.
Each layer imports only from the layers below it (``tests/omip/test_layers.py``).
"""

from importlib import metadata

from omip.core.artifacts import ArtifactError, generated_dir
from omip.core.artifacts import function as generated_function
from omip.core.artifacts import robot as generated_robot
from omip.core.artifacts import use as use_generated
from omip.core.params import Initial, ParameterError, Params
from omip.model.controllers import (
    ALL_CONTROLLERS,
    CONTROLLER_TABLE,
    CONTROLLERS,
    PLANTS,
    Controller,
)
from omip.model.designs import LqrWeights, OuterLoop, lqr_gain, lqr_gain_3d
from omip.model.firmware import StepCommand, StepReference, StepState, control_step, motor_duty
from omip.model.iosys import closed_loop_iosys, controller_iosys, plant_iosys
from omip.model.layout import signals, wheel_names
from omip.model.nmpc import Nmpc, NmpcOptions, NmpcStep
from omip.model.paths import ReferencePath
from omip.run.experiment import Hardware, run_experiment
from omip.run.logs import Log, LogError, read_log, write_log
from omip.run.metrics import run_metrics
from omip.run.pil import PilRun, run_pil, run_sil
from omip.run.sampled import run as run_sampled
from omip.run.simulation import Simulation, simulate
from omip.show.animation import AnimationError, animate, filmstrip
from omip.show.animation import load as load_simulation
from omip.show.animation import save as save_simulation
from omip.studies.comparison import compare
from omip.studies.design import Design, Excitation
from omip.studies.design import design as design_experiment
from omip.studies.identify import Fit, IdentifyError, identify
from omip.studies.identify import fit as fit_parameters
from omip.studies.processor import processor_in_the_loop
from omip.studies.reproduction import reproduce
from omip.studies.robustness import disk_margins, monte_carlo, region_of_attraction
from omip.studies.sweeps import SweepError, SweepSpec, sweep
from omip.studies.tracking import track

try:
    __version__ = metadata.version("omip")
except metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "ALL_CONTROLLERS",
    "CONTROLLERS",
    "CONTROLLER_TABLE",
    "PLANTS",
    "AnimationError",
    "ArtifactError",
    "Controller",
    "Design",
    "Excitation",
    "Fit",
    "Hardware",
    "IdentifyError",
    "Initial",
    "Log",
    "LogError",
    "LqrWeights",
    "Nmpc",
    "NmpcOptions",
    "NmpcStep",
    "OuterLoop",
    "ParameterError",
    "Params",
    "PilRun",
    "ReferencePath",
    "Simulation",
    "StepCommand",
    "StepReference",
    "StepState",
    "SweepError",
    "SweepSpec",
    "__version__",
    "animate",
    "closed_loop_iosys",
    "compare",
    "control_step",
    "controller_iosys",
    "design_experiment",
    "disk_margins",
    "filmstrip",
    "fit_parameters",
    "generated_dir",
    "generated_function",
    "generated_robot",
    "identify",
    "load_simulation",
    "lqr_gain",
    "lqr_gain_3d",
    "monte_carlo",
    "motor_duty",
    "plant_iosys",
    "processor_in_the_loop",
    "read_log",
    "region_of_attraction",
    "reproduce",
    "run_experiment",
    "run_metrics",
    "run_pil",
    "run_sampled",
    "run_sil",
    "save_simulation",
    "signals",
    "simulate",
    "sweep",
    "track",
    "use_generated",
    "wheel_names",
    "write_log",
]
