"""The model against measured MEMS VLM chips (``data/measured_chips.json``): the heater power
the model needs at each chip's measured flow and loss, and the mass flow the model's nozzle
passes at the chip's throat and pressure. For validation, never for fitting: nothing here
changes a parameter of the model (docs/validation.md §9).

    >>> import vlm.measured
    >>> for row in vlm.measured.compare():
    ...     print(row["name"], row["heater_power_w"], row["model_heater_power_w"])
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from vlm._vlm import Scenario, nozzle, required_heater_power

#: The data file in a clone of the repository.
DATA = Path(__file__).resolve().parents[2] / "data" / "measured_chips.json"

#: Liquid inlet temperature, K: the data do not give it; room temperature is *our
#: assumption* (a 10 K error moves the modelled power by 0.3 %: the liquid term is
#: m c_p dT, 0.55 mg/s x 4.2 kJ/(kg K) x 10 K = 0.02 W).
INLET_TEMPERATURE_K = 293.15


def chip_nozzle(throat_area_m2: float) -> Scenario:
    """The paper's thruster with a chip's throat: the exact flow term (3) on the IF97
    saturation line, the chamber gas at saturation, discharge coefficient 1."""
    return Scenario.paper().with_overrides(
        {
            "thruster.throat_area_m2": throat_area_m2,
            "thruster.nozzle_flow_model": "antoine",
            "thruster.saturation": "if97",
            "thruster.exhaust_temperature": "saturation",
        }
    )


def pressure_for_flow(sc: Scenario, mass_flow_kg_s: float, upper_pa: float) -> float:
    """The chamber pressure at which `sc`'s nozzle passes `mass_flow_kg_s`, Pa (bisection on
    the monotone flow, below `upper_pa`; NaN if even `upper_pa` passes less)."""
    lo, hi = 1e3, upper_pa
    if nozzle(sc, hi)["mass_flow_kg_s"] < mass_flow_kg_s:
        return float("nan")
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if nozzle(sc, mid)["mass_flow_kg_s"] < mass_flow_kg_s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def compare(path: Path | str = DATA, inlet_temperature_k: float = INLET_TEMPERATURE_K) -> list[dict[str, Any]]:
    """One row per chip of the data file: the measured values, the heater power the model
    needs at the measured flow, pressure and loss (:func:`vlm.required_heater_power`, vapour
    leaving at the chip temperature where the file gives one, saturated otherwise), and the
    nozzle's flow at the chip's throat (width x channel depth) and inlet pressure."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    depth_m = data["channel_depth_um"] * 1e-6
    rows = []
    for chip in data["chips"]:
        p_pa = chip["inlet_pressure_bar"] * 1e5
        m_kg_s = chip["mass_flow_mg_s"] * 1e-6
        power = required_heater_power(
            m_kg_s, p_pa, inlet_temperature_k, chip["environmental_loss_w"], chip["temperature_k"]
        )
        area = chip["throat_width_um"] * 1e-6 * depth_m
        sc = chip_nozzle(area)
        model_flow = nozzle(sc, p_pa)["mass_flow_kg_s"]
        rows.append(
            {
                "name": chip["name"],
                "inlet_pressure_pa": p_pa,
                "mass_flow_kg_s": m_kg_s,
                "heater_power_w": chip["heater_power_w"],
                "loss_w": chip["environmental_loss_w"],
                "temperature_k": chip["temperature_k"],
                "throat_area_m2": area,
                "model_liquid_w": power["liquid_w"],
                "model_latent_w": power["latent_w"],
                "model_superheat_w": power["superheat_w"],
                "model_heater_power_w": power["total_w"],
                "heater_power_error": power["total_w"] / chip["heater_power_w"] - 1.0,
                "model_mass_flow_kg_s": model_flow,
                "mass_flow_ratio": model_flow / m_kg_s,
                "pressure_for_measured_flow_pa": pressure_for_flow(sc, m_kg_s, p_pa),
            }
        )
    return rows
