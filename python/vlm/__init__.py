"""vlm: simulator of vaporizing liquid microthruster (VLM) propulsion.

The numerics live in the Rust crate ``vlm-core``; this package is a thin Python front
over its extension module ``vlm._vlm``. After Silva et al., "A Comprehensive Model for
Control of Vaporizing Liquid Microthrusters", IEEE TCST 2018.

- :class:`Scenario`: a run's parameters and commands. ``Scenario.paper()`` is the paper's
  Section V scenario; ``Scenario.from_json(text)`` / ``Scenario.from_file(path)`` parse a
  scenario document (fields left out take the paper's values); ``scenario.to_json()``;
  ``scenario.with_overrides({"thruster.beta1": 700.0, "valve.turns": 1100})`` returns a
  new scenario with values replaced at dotted paths into the JSON document
  (``thruster.alpha1`` / ``beta1`` / ``alpha2`` / ``beta2`` are short for the explicit
  linearisation coefficients; a Taylor linearisation is first made explicit with its own
  values).
- :func:`simulate`: one run -> :class:`Run` with ``run.t`` (s), ``run.signals`` (name ->
  numpy array, SI units in the names: ``thruster0.thrust_n``, ``valve0.current_a``,
  ``tank.pressure_pa``, ``attitude.euler_deg.roll``, ...), ``run.summary`` (the fields of
  ``vlm run --json``) and ``run.to_pandas()`` (needs pandas).
- :class:`Simulation`: a run its caller advances (``step()``, one PWM period;
  ``advance_to(t_s)``, to a time on the PWM grid), reading ``time_s``, ``state``, the last
  ``sample`` (the names of ``Run.signals``) and ``summary()`` in between; ``to_run()`` gives
  what is recorded so far as a :class:`Run`. Stepped to the end, it gives exactly
  :func:`simulate`'s run.
- :func:`sweep`: many variants in parallel (rayon, GIL released), one numpy array per
  scalar summary field plus ``error``; results do not depend on ``threads``. With
  ``client=`` (a ``dask.distributed.Client``) the variants go to the cluster in chunks;
  with ``store=DIR`` they are streamed to a resumable Parquet dataset; ``progress`` shows
  a tqdm bar. A SALib
  sample matrix ``X`` (one column per parameter) goes in as
  ``vlm.sweep(scenario, dict(zip(problem["names"], X.T)))``, and any output array of the
  result is the ``Y`` that ``SALib.analyze.sobol.analyze(problem, Y)`` (or ``morris``)
  takes.
- :class:`ChannelModel`: one valve + thruster channel (``state_names``,
  ``initial_state()``, ``rhs(t, y, voltage_v, tank_pressure_pa)``) for SciPy and control
  design.
- :func:`attitude_matrices`: the rigid body's inertia and the layout's torque matrix ``B``
  of eq. (9) (for an attitude controller or allocation of your own).
- :func:`linearize`: A, B, C, D of a scenario's plant about an operating point
  (:class:`LinearModel`, ``.to_control()`` / ``.to_scipy()``): one channel across the PWM
  (the period map of :class:`PeriodMap`, discrete) or the attitude (continuous).
- :func:`characterize`: the thruster datasheet (impulse bit against on-time, minimum
  impulse bit, delays, rise and fall times, steady thrust and Isp against duty) as numpy
  tables (:class:`Datasheet`); :mod:`vlm.basilisk` exports it as a Basilisk thruster
  (Basilisk itself is imported only when a function of it needs Basilisk), and
  ``vlm.basilisk.VlmThrusters`` puts vlm's thrusters inside a Basilisk simulation.
- :func:`calibrate`: fits a scenario's parameters to test data (thrust-stand traces,
  :class:`vlm.calibration.Trace`; measured operating points,
  :class:`vlm.calibration.OperatingPoints`) by bounded least squares (SciPy), with standard
  errors, correlations and the parameters the data cannot determine
  (:class:`vlm.calibration.Calibration`).

Installed from the registry as ``pip install vlm-propulsion`` (the name ``vlm`` there is an
unrelated project); the import name is ``vlm``. The package's optional extras (``dask``,
``parquet``, ``progress``, ``pandas``, ``scipy``, ``control``, ``plot``, ``basilisk``,
``salib``) are named by the ImportError of the function that needs one. The ``vlm`` command
comes with the package (``vlm --help``, or ``python -m vlm``).
- :mod:`vlm.measured`: the model against measured chips (the shipped TU Delft chips, or
  your own file or records).
- :mod:`vlm.saturation`: the Antoine equation (11) and its linearisation.
- :mod:`vlm.sensitivity`: the paper's sensitivity analysis (Table II);
  ``python -m vlm.sensitivity``.

Errors raised by vlm derive from :class:`VlmError`:

- :class:`ScenarioError`: a scenario or parameter set is invalid (the message names the
  field path and the value; the attributes ``field``, ``value`` and ``allowed`` hold them,
  each ``None`` where the error does not know it);
- :class:`SimulationError`: a simulation could not be carried out (the message names the
  simulated time and the state component; the attributes ``time_s`` and ``component``).

Invalid arguments of the plain functions (a negative pressure, an array of the wrong
dtype or shape) raise the built-in :class:`ValueError` or :class:`TypeError`; Ctrl-C
during a run or a sweep raises :class:`KeyboardInterrupt`.
"""

from vlm import basilisk, calibration, measured, saturation, sensitivity
from vlm.calibration import calibrate
from vlm.datasheet import Datasheet, characterize
from vlm._vlm import (
    ChannelModel,
    PeriodMap,
    Run,
    Scenario,
    ScenarioError,
    Simulation,
    SimulationError,
    VlmError,
    __version__,
    attitude_matrices,
    nozzle,
    required_heater_power,
    simulate,
)
from vlm._sweep import sweep
from vlm.linear import LinearModel, linearize

__all__ = [
    "ChannelModel",
    "LinearModel",
    "PeriodMap",
    "Datasheet",
    "Run",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "SimulationError",
    "VlmError",
    "__version__",
    "attitude_matrices",
    "basilisk",
    "calibrate",
    "calibration",
    "linearize",
    "measured",
    "characterize",
    "nozzle",
    "required_heater_power",
    "saturation",
    "sensitivity",
    "simulate",
    "sweep",
]
