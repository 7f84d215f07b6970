"""The comparison with measured chips (docs/validation.md §9): pinned to the data file, and
the heater power against the steady-flow energy balance written out independently."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

import vlm
import vlm.measured

ROOT = Path(__file__).resolve().parents[2]
DATA = json.loads((ROOT / "python" / "vlm" / "data" / "measured_chips.json").read_text(encoding="utf-8"))


def test_the_comparison_reads_every_chip_of_the_data_file() -> None:
    rows = vlm.measured.compare()
    assert [r["name"] for r in rows] == [c["name"] for c in DATA["chips"]]
    for r, c in zip(rows, DATA["chips"]):
        assert r["inlet_pressure_pa"] == c["inlet_pressure_bar"] * 1e5
        assert r["mass_flow_kg_s"] == c["mass_flow_mg_s"] * 1e-6
        assert r["heater_power_w"] == c["heater_power_w"]
        assert r["loss_w"] == c["environmental_loss_w"]
        assert r["throat_area_m2"] == pytest.approx(c["throat_width_um"] * DATA["channel_depth_um"] * 1e-12, rel=1e-15)


def test_the_shipped_data_is_package_data() -> None:
    # Read through importlib.resources from the package (the installed-package check,
    # tests/installed, runs compare() from a wheel outside the tree).
    assert vlm.measured.shipped_data() == DATA


def test_any_chips_given_as_records_columns_or_files(tmp_path: Path) -> None:
    shipped = vlm.measured.compare()
    records = [dict(c, channel_depth_um=DATA["channel_depth_um"]) for c in DATA["chips"]]
    assert vlm.measured.compare(records) == shipped
    columns = {k: [r.get(k) for r in records] for k in records[0]}
    assert vlm.measured.compare(columns) == shipped
    # Another file of the same columns, without the file-level depth: the argument gives it.
    other = tmp_path / "mine.json"
    other.write_text(json.dumps({"chips": DATA["chips"]}), encoding="utf-8")
    assert vlm.measured.compare(other, channel_depth_um=DATA["channel_depth_um"]) == shipped
    # A CSV file, empty cells missing.
    csv = tmp_path / "mine.csv"
    keys = list(records[0])
    csv.write_text(
        ",".join(keys) + "\n" + "\n".join(",".join("" if r[k] is None else str(r[k]) for k in keys) for r in records) + "\n",
        encoding="utf-8",
    )
    from_csv = vlm.measured.compare(csv)
    for a, b in zip(from_csv, shipped):
        assert a.keys() == b.keys()
        for k in a:
            assert a[k] == pytest.approx(b[k], rel=1e-12) if isinstance(b[k], float) else a[k] == b[k]


def test_a_missing_column_names_the_column_the_row_and_the_result(tmp_path: Path) -> None:
    other = tmp_path / "mine.json"
    other.write_text(json.dumps({"chips": DATA["chips"]}), encoding="utf-8")
    with pytest.raises(ValueError, match=r"chip_5: column 'channel_depth_um' is missing, and the 'nozzle' result needs it"):
        vlm.measured.compare(other)
    # The heater half needs only flow, pressure and loss (and the inlet temperature, which
    # has a default and may be a column).
    minimal = [{"mass_flow_mg_s": 0.55, "inlet_pressure_bar": 4.8, "environmental_loss_w": 5.82}]
    (row,) = vlm.measured.compare(minimal, results=["heater_power"])
    assert row["name"] == "row 0" and row["heater_power_w"] is None
    assert math.isnan(row["heater_power_error"])
    assert "model_mass_flow_kg_s" not in row
    ref = vlm.required_heater_power(0.55e-6, 4.8e5, vlm.measured.INLET_TEMPERATURE_K, 5.82, None)
    assert row["model_heater_power_w"] == ref["total_w"]
    (warm,) = vlm.measured.compare([dict(minimal[0], inlet_temperature_k=303.15)], results=["heater_power"])
    assert warm["model_heater_power_w"] == vlm.required_heater_power(0.55e-6, 4.8e5, 303.15, 5.82, None)["total_w"]
    with pytest.raises(ValueError, match=r"row 0: column 'environmental_loss_w' is missing, and the 'heater_power'"):
        vlm.measured.compare([{"mass_flow_mg_s": 0.55, "inlet_pressure_bar": 4.8}], results=["heater_power"])
    with pytest.raises(ValueError, match=r"column 'throat_width_um' is missing, and the 'nozzle' result"):
        vlm.measured.compare(minimal)
    with pytest.raises(ValueError, match=r"results = \['power'\]: each must be one of"):
        vlm.measured.compare(minimal, results=["power"])
    with pytest.raises(ValueError, match=r"mass_flow_mg_s = 'fast' is not a number"):
        vlm.measured.compare([dict(minimal[0], mass_flow_mg_s="fast")], results=["heater_power"])


def test_the_validation_table_shows_the_data_file() -> None:
    text = (ROOT / "docs" / "validation.md").read_text(encoding="utf-8")
    table = re.search(r"<!-- generated: measured_power -->(.*?)<!-- end generated -->", text, re.S)
    assert table
    for c in DATA["chips"]:
        row = next(line for line in table.group(1).splitlines() if line.startswith(f"| {c['name']} |"))
        cells = [x.strip() for x in row.strip("|").split("|")]
        assert float(cells[1]) == pytest.approx(c["inlet_pressure_bar"], abs=0.005)
        assert float(cells[2]) == pytest.approx(c["mass_flow_mg_s"], abs=0.005)
        assert float(cells[3]) == pytest.approx(c["environmental_loss_w"], abs=0.005)
        assert float(cells[6]) == pytest.approx(c["heater_power_w"], abs=0.005)


def test_the_heater_power_is_the_loss_plus_the_enthalpy_rise() -> None:
    # Written out: warming, latent heat and superheat add up to h2(T_out, p) - h1(T_in, p);
    # with no loss and no flow the heater needs nothing.
    p = vlm.required_heater_power(0.55e-6, 4.8e5, 293.15, 5.82, None)
    assert p["total_w"] == pytest.approx(p["loss_w"] + p["propellant_w"], rel=1e-15)
    assert p["propellant_w"] == pytest.approx(p["liquid_w"] + p["latent_w"] + p["superheat_w"], rel=1e-15)
    assert p["superheat_w"] == 0.0
    # Steam tables (IAPWS-IF97) at 0.5 MPa: h' = 640.09 kJ/kg, h'' = 2748.1 kJ/kg; at 20 C
    # and 0.5 MPa, h = 84.31 kJ/kg (as in vlm-core's energy tests). Printed to 5 digits:
    # 0.1 and 0.15 kJ/kg of slack.
    q = vlm.required_heater_power(1.0, 5e5, 293.15)
    assert q["liquid_w"] == pytest.approx(640.09e3 - 84.31e3, abs=0.1e3)
    assert q["latent_w"] == pytest.approx(2748.1e3 - 640.09e3, abs=0.15e3)
    none = vlm.required_heater_power(0.0, 4.8e5, 293.15)
    assert none["total_w"] == 0.0
    hot = vlm.required_heater_power(0.55e-6, 4.8e5, 293.15, 0.0, 500.0)
    assert hot["superheat_w"] > 0.0 and hot["total_w"] > p["propellant_w"]
    with pytest.raises(ValueError, match="mass_flow_kg_s"):
        vlm.required_heater_power(-1.0, 4.8e5, 293.15)
    with pytest.raises(ValueError, match="pressure_pa"):
        vlm.required_heater_power(1e-6, 0.0, 293.15)


def test_the_nozzle_of_a_scenario_at_a_pressure_is_the_run_s_nozzle() -> None:
    sc = vlm.Scenario.paper().with_overrides({"duration_s": 2.0, "commands": [
        {"kind": "thrust", "at_s": 0.0, "thrust_n": [1e-3, 1e-3, 1e-3, 1e-3]}]})
    run = vlm.simulate(sc)
    p1 = float(run.signals["thruster0.chamber_pressure_pa"][-1])
    n = vlm.nozzle(sc, p1)
    assert n["thrust_n"] == pytest.approx(float(run.signals["thruster0.thrust_n"][-1]), rel=1e-12)
    assert n["mass_flow_kg_s"] == pytest.approx(float(run.signals["thruster0.nozzle_mass_flow_kg_s"][-1]), rel=1e-12)
    with pytest.raises(ValueError, match="thruster = 4"):
        vlm.nozzle(sc, p1, thruster=4)
