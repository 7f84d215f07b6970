"""The model against measured VLM chips: the heater power the model needs at each chip's
measured flow and loss, and the mass flow the model's nozzle passes at the chip's throat and
pressure. For validation, never for fitting: nothing here changes a parameter of the model
(docs/validation.md §9).

    >>> import vlm
    >>> for row in vlm.measured.compare():          # the two TU Delft chips shipped with vlm
    ...     print(row["name"], row["heater_power_w"], row["model_heater_power_w"])

:func:`compare` takes the shipped data (:func:`shipped_data`, ``vlm/data/measured_chips.json``
inside the installed package), a file of your own (JSON or CSV) or records (a list of dicts,
a dict of columns, a pandas DataFrame). The columns, with the units of the file (the
functions' results are SI):

================================ ====== ====================================================
column                           unit   needed by
================================ ====== ====================================================
``name``                         --     optional (``row <i>`` otherwise)
``mass_flow_mg_s``               mg/s   ``heater_power``, ``nozzle``
``inlet_pressure_bar``           bar    ``heater_power``, ``nozzle``
``environmental_loss_w``         W      ``heater_power`` (the loss to the surroundings,
                                        measured without flow at the operating temperature)
``inlet_temperature_k``          K      optional: the liquid's feed temperature (default: the
                                        ``inlet_temperature_k`` argument, 293.15 K)
``temperature_k``                K      optional: the chip temperature at which the vapour
                                        leaves (empty or null: saturated at the pressure)
``heater_power_w``               W      optional: the measured heater power, compared with
                                        the model's (``heater_power_error``)
``throat_width_um``              um     ``nozzle`` (rectangular throat: width x depth)
``channel_depth_um``             um     ``nozzle``: a column, a field of the JSON document
                                        (as in the shipped file), or the ``channel_depth_um``
                                        argument (which takes precedence)
================================ ====== ====================================================

A JSON file is either a document ``{"chips": [records...], "channel_depth_um": ...}`` (the
shipped file's form) or a list of records; a CSV file has the columns as its header (empty
cells are missing values). Columns not listed are ignored. A column that a requested result
needs and a row lacks is an error naming the column, the row and the result.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, Union

from vlm._vlm import Scenario, nozzle, required_heater_power

#: Liquid inlet temperature, K, where the data give none: room temperature is *our
#: assumption* (a 10 K error moves the modelled power by 0.3 %: the liquid term is
#: m c_p dT, 0.55 mg/s x 4.2 kJ/(kg K) x 10 K = 0.02 W).
INLET_TEMPERATURE_K = 293.15

#: The results :func:`compare` can compute, and the columns each needs.
RESULTS: dict[str, tuple[str, ...]] = {
    "heater_power": ("mass_flow_mg_s", "inlet_pressure_bar", "environmental_loss_w"),
    "nozzle": ("mass_flow_mg_s", "inlet_pressure_bar", "throat_width_um", "channel_depth_um"),
}

#: A data source: a path (JSON or CSV), a JSON document of the shipped file's form, records,
#: or columns.
Data = Union[str, Path, Mapping[str, Any], Sequence[Mapping[str, Any]], Any]


def shipped_data() -> dict[str, Any]:
    """The measured chips shipped with vlm (``vlm/data/measured_chips.json`` in the installed
    package, read through :mod:`importlib.resources`): two TU Delft MEMS chips; the file names
    its source."""
    text = resources.files("vlm").joinpath("data").joinpath("measured_chips.json").read_text(encoding="utf-8")
    doc: dict[str, Any] = json.loads(text)
    return doc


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


def _read_file(path: Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    if path.suffix.lower() == ".csv":
        with path.open(newline="", encoding="utf-8") as f:
            return [dict(r) for r in csv.DictReader(f)], {}
    return _from_object(json.loads(path.read_text(encoding="utf-8")), str(path))


def _from_object(data: Any, source: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """(records, file-level fields) of a document, records or columns."""
    if isinstance(data, Mapping):
        if "chips" in data:
            common = {k: v for k, v in data.items() if k != "chips"}
            return _from_object(data["chips"], source)[0], common
        columns = {k: list(v) for k, v in data.items()}
        lengths = {len(v) for v in columns.values()}
        if len(lengths) > 1:
            raise ValueError(f"{source}: the columns have different lengths: {sorted(lengths)}")
        n = lengths.pop() if lengths else 0
        return [{k: v[i] for k, v in columns.items()} for i in range(n)], {}
    if hasattr(data, "to_dict") and hasattr(data, "columns"):  # a pandas DataFrame
        return [dict(r) for r in data.to_dict("records")], {}
    if isinstance(data, Iterable) and not isinstance(data, (str, bytes)):
        records = list(data)
        for i, r in enumerate(records):
            if not isinstance(r, Mapping):
                raise TypeError(f"{source}: record {i} is a {type(r).__name__}, not a mapping of columns")
        return [dict(r) for r in records], {}
    raise TypeError(
        f"data: expected a path, a JSON document with 'chips', records or columns, got {type(data).__name__}"
    )


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, str) and value.strip() == "") or (
        isinstance(value, float) and math.isnan(value)
    )


class _Row:
    """One record's values, with errors that name the column, the row and the result."""

    def __init__(self, record: dict[str, Any], common: dict[str, Any], index: int, source: str) -> None:
        self.record, self.common, self.source = record, common, source
        self.name = str(record["name"]) if not _missing(record.get("name")) else f"row {index}"

    def optional(self, column: str) -> float | None:
        value = self.record.get(column)
        if _missing(value):
            value = self.common.get(column)
        if value is None or _missing(value):
            return None
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{self.source}: {self.name}: {column} = {value!r} is not a number") from None

    def needed(self, column: str, result: str) -> float:
        value = self.optional(column)
        if value is None:
            raise ValueError(
                f"{self.source}: {self.name}: column '{column}' is missing, and the '{result}' result needs it"
                + (" (or pass channel_depth_um=)" if column == "channel_depth_um" else "")
                + (f" (or ask for results={tuple(r for r in RESULTS if r != result)})" if len(RESULTS) > 1 else "")
            )
        return value


def compare(
    data: Data | None = None,
    *,
    results: Sequence[str] = ("heater_power", "nozzle"),
    channel_depth_um: float | None = None,
    inlet_temperature_k: float = INLET_TEMPERATURE_K,
) -> list[dict[str, Any]]:
    """One row per chip: the measured values and, for each of `results`,

    - ``"heater_power"``: the heater power the model needs at the measured flow, pressure and
      loss (:func:`vlm.required_heater_power`, vapour leaving at the chip temperature where
      given, saturated otherwise): ``model_liquid_w``, ``model_latent_w``,
      ``model_superheat_w``, ``model_heater_power_w`` and, where the measured heater power is
      given, ``heater_power_error`` (model / measured - 1; NaN otherwise);
    - ``"nozzle"``: the flow of the model's nozzle at the chip's throat (width x channel
      depth) and inlet pressure: ``throat_area_m2``, ``model_mass_flow_kg_s``,
      ``mass_flow_ratio`` (model / measured) and ``pressure_for_measured_flow_pa``.

    `data` is the shipped chips (None), a path, a document, records or columns (the module's
    column table); `channel_depth_um` supplies (and overrides) the channel depth of every row;
    a row's ``inlet_temperature_k`` column overrides `inlet_temperature_k`. Values in the
    rows are SI: ``inlet_pressure_pa``, ``mass_flow_kg_s``, ``heater_power_w``, ``loss_w``,
    ``temperature_k`` (None where not given).
    """
    unknown = [r for r in results if r not in RESULTS]
    if unknown or not results:
        raise ValueError(f"results = {list(results)!r}: each must be one of {sorted(RESULTS)}")
    if data is None:
        source = "vlm/data/measured_chips.json"
        records, common = _from_object(shipped_data(), source)
    elif isinstance(data, (str, Path)):
        source = str(data)
        records, common = _read_file(Path(data))
    else:
        source = "data"
        records, common = _from_object(data, source)
    if channel_depth_um is not None:
        common = {**common, "channel_depth_um": channel_depth_um}
        records = [{**r, "channel_depth_um": channel_depth_um} for r in records]
    rows = []
    for i, record in enumerate(records):
        chip = _Row(record, common, i, source)
        # The needed columns first, so that a missing one is named before any computation.
        for result in results:
            for column in RESULTS[result]:
                chip.needed(column, result)
        p_pa = chip.needed("inlet_pressure_bar", results[0]) * 1e5
        m_kg_s = chip.needed("mass_flow_mg_s", results[0]) * 1e-6
        measured_power = chip.optional("heater_power_w")
        temperature_k = chip.optional("temperature_k")
        row: dict[str, Any] = {
            "name": chip.name,
            "inlet_pressure_pa": p_pa,
            "mass_flow_kg_s": m_kg_s,
            "heater_power_w": measured_power,
            "loss_w": chip.optional("environmental_loss_w"),
            "temperature_k": temperature_k,
        }
        if "heater_power" in results:
            t_in = chip.optional("inlet_temperature_k")
            power = required_heater_power(
                m_kg_s,
                p_pa,
                inlet_temperature_k if t_in is None else t_in,
                chip.needed("environmental_loss_w", "heater_power"),
                temperature_k,
            )
            row.update(
                {
                    "model_liquid_w": power["liquid_w"],
                    "model_latent_w": power["latent_w"],
                    "model_superheat_w": power["superheat_w"],
                    "model_heater_power_w": power["total_w"],
                    "heater_power_error": (
                        power["total_w"] / measured_power - 1.0 if measured_power else float("nan")
                    ),
                }
            )
        if "nozzle" in results:
            area = chip.needed("throat_width_um", "nozzle") * 1e-6 * chip.needed("channel_depth_um", "nozzle") * 1e-6
            sc = chip_nozzle(area)
            model_flow = nozzle(sc, p_pa)["mass_flow_kg_s"]
            row.update(
                {
                    "throat_area_m2": area,
                    "model_mass_flow_kg_s": model_flow,
                    "mass_flow_ratio": model_flow / m_kg_s,
                    "pressure_for_measured_flow_pa": pressure_for_flow(sc, m_kg_s, p_pa),
                }
            )
        rows.append(row)
    return rows
