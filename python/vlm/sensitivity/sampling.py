"""The design of the sensitivity analysis: Table I's parameters (scenario paths with their
minimum, reference and maximum), the outputs read from each run, and the full factorial of
the parameters' extremes."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "QUICK_THRUSTER",
    "QUICK_VALVE",
    "THRUSTER_OUTPUTS",
    "THRUSTER_PARAMETERS",
    "VALVE_OUTPUTS",
    "VALVE_PARAMETERS",
    "FloatArray",
    "Output",
    "Parameter",
    "full_factorial",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Parameter:
    """One row of Table I: a scenario path and its minimum, reference and maximum."""

    symbol: str
    path: str
    minimum: float
    reference: float
    maximum: float
    unit: str
    description: str


@dataclass(frozen=True)
class Output:
    """A model output: its key, the :func:`vlm.sweep` field it is read from, a label.

    With ``per_second``, the field is a run total (e.g. ``propellant_used_kg``) and the
    output is its mean rate over the run (divided by ``simulated_time_s``).
    """

    key: str
    field: str
    label: str
    per_second: bool = False


# Table I, thruster model (paper order). SI units.
THRUSTER_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("a_T", "thruster.vaporization.a_t_m3_k", 1.62e-11, 1.63e-11, 1.64e-11, "m^3/K", "vaporisation (16)"),
    Parameter("a_p", "thruster.vaporization.a_p_m3_pa", -7.56e-15, -7.45e-15, -7.33e-15, "m^3/Pa", "vaporisation (16)"),
    Parameter("b", "thruster.vaporization.b_m3", -5.20e-10, -4.36e-10, -3.52e-10, "m^3", "vaporisation (16)"),
    Parameter("A", "thruster.vaporization.rate_1_s", 70.0, 75.0, 80.0, "1/s", "vaporisation (17)"),
    Parameter("alpha1", "thruster.alpha1", 0.046, 0.048, 0.05, "K^-1/2", "nozzle (15)"),
    Parameter("beta1", "thruster.beta1", 197.22, 626.99, 1075.32, "Pa K^-1/2", "nozzle (15)"),
    Parameter("alpha2", "thruster.alpha2", 0.0021, 0.0023, 0.0025, "K^-1", "pressure (20)"),
    Parameter("beta2", "thruster.beta2", 20.43, 62.17, 104.29, "Pa K^-1", "pressure (20)"),
    Parameter("tau", "thruster.heater.time_constant_s", 100.0, 120.0, 140.0, "s", "temperature (23)"),
    Parameter("K", "thruster.heater.gain_k_w_s", 25.0, 30.0, 35.0, "K/(W s)", "temperature (23)"),
)

# Table I, valve model (paper order), +-10 % around the reference; N and R_c around
# Table III's values (Table I's two rows are swapped).
VALVE_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("L_p", "valve.plate_length_m", 0.90e-3, 1.00e-3, 1.10e-3, "m", "parallel-plate length (Fig. 6)"),
    Parameter("d_i", "valve.inlet_diameter_m", 0.90e-3, 1.00e-3, 1.10e-3, "m", "inlet diameter (Fig. 6)"),
    Parameter("d_s", "valve.solenoid_diameter_m", 4.50e-3, 5.00e-3, 5.50e-3, "m", "solenoid diameter (Fig. 6)"),
    Parameter("N", "valve.turns", 900.0, 1000.0, 1100.0, "1", "number of turns"),
    Parameter("R_c", "valve.coil_resistance_ohm", 27.9, 31.0, 34.1, "Ohm", "coil resistance"),
    Parameter("a", "valve.iron_strip_length_m", 3.60e-3, 4.00e-3, 4.40e-3, "m", "iron strip length (Fig. 6)"),
    Parameter("d_g0", "valve.initial_air_gap_m", 2.25e-3, 2.50e-3, 2.75e-3, "m", "initial air gap (Fig. 6)"),
    Parameter("g", "valve.side_air_gap_m", 2.70e-4, 3.00e-4, 3.30e-4, "m", "side air gap (Fig. 6)"),
    Parameter("M", "valve.plunger_mass_kg", 7.20e-4, 8.00e-4, 8.80e-4, "kg", "plunger mass"),
    Parameter("c", "valve.damping_n_s_m", 450.0, 500.0, 550.0, "N s/m", "viscous damping"),
    Parameter("k", "valve.spring_stiffness_n_m", 12150.0, 13500.0, 14850.0, "N/m", "spring stiffness"),
)

THRUSTER_OUTPUTS: tuple[Output, ...] = (
    Output("thrust", "window.thrust_n", "thrust"),
    Output("specific_impulse", "window.specific_impulse_s", "specific impulse"),
)
# The valve's output is the mass it delivers over the whole run (its mean flow): over the
# last second alone the mean valve flow is the nozzle flow plus the slow change of the liquid
# stored in the chamber, which the valve parameters hardly affect. The thrust over the last
# second shows whether the loop still holds the command.
VALVE_OUTPUTS: tuple[Output, ...] = (
    Output("valve_mass_flow", "propellant_used_kg", "valve mass flow (mean over the run)", per_second=True),
    Output("thrust", "window.thrust_n", "thrust (valve study)"),
)


# The parameters of the quick mode (the paper's strongest ones; 2^3 runs per model).
QUICK_THRUSTER = ("alpha1", "beta1", "beta2")
QUICK_VALVE = ("N", "R_c", "c")


def full_factorial(parameters: Sequence[Parameter]) -> FloatArray:
    """Every combination of each parameter's minimum and maximum: shape (2^k, k).

    Row ``i`` sets parameter ``j`` to its maximum where bit ``k - 1 - j`` of ``i`` is set
    (the first parameter varies slowest).
    """
    levels = [(p.minimum, p.maximum) for p in parameters]
    rows = list(itertools.product(*levels))
    return np.array(rows, dtype=np.float64).reshape(len(rows), len(parameters))
