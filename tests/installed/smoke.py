"""The installed package's public API, as a new user meets it: run by ``make test-installed``
with the Python of a fresh venv that holds only the wheel and its runtime dependencies
(numpy), from a directory outside the checkout.

    python tests/installed/smoke.py --checkout /path/to/clone [--extras-missing]

Each check prints one line; the last line is ``N passed, M failed`` and the exit code is 1 if
any failed. ``--extras-missing`` also checks that each optional extra's absence is reported
by an ImportError that names the extra to install (run before the extras are installed).
Plain Python, not pytest: the venv holds only what a user's would.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tally import Tally  # beside this script

CHECKS: list[tuple[str, Callable[[], None]]] = []


def check(fn: Callable[[], None]) -> Callable[[], None]:
    CHECKS.append((fn.__name__, fn))
    return fn


def expect_import_error(extra: str, call: Callable[[], Any]) -> None:
    """`call` raises ImportError with the command that installs `extra`."""
    hint = f"pip install 'vlm-propulsion[{extra}]'"
    try:
        call()
    except ImportError as e:
        assert hint in str(e), f"ImportError without {hint!r}: {e}"
    else:
        raise AssertionError(f"no ImportError: is the {extra} extra installed in this venv?")


ARGS = argparse.Namespace()


@check
def the_package_is_the_installed_one_not_the_checkout() -> None:
    import vlm

    here = Path(vlm.__file__).resolve()
    assert ARGS.checkout not in here.parents, f"vlm imported from the checkout: {here}"
    assert Path(sys.prefix).resolve() in here.parents, f"vlm not from this venv ({sys.prefix}): {here}"
    from importlib.metadata import distribution

    assert distribution("vlm-propulsion").version == vlm.__version__


@check
def import_vlm_gives_every_documented_submodule_and_not_basilisk() -> None:
    import vlm

    for name in ("measured", "basilisk", "saturation", "sensitivity"):
        assert hasattr(vlm, name), f"vlm.{name} after import vlm"
    assert "Basilisk" not in sys.modules, "import vlm imported Basilisk"
    for name in vlm.__all__:
        getattr(vlm, name)


@check
def simulate() -> None:
    import vlm

    sc = vlm.Scenario.paper().with_overrides({"duration_s": 2.0, "tank.initial_pressure_pa": 4e5})
    run = vlm.simulate(sc, log_rate_hz=100.0)
    assert run.t.shape == run.signals["thruster0.thrust_n"].shape and run.t.size > 100
    assert run.summary["total_impulse_n_s"] > 0


@check
def built_in_scenarios_without_the_source_tree() -> None:
    import vlm

    names = vlm.Scenario.builtin_names()
    assert "paper" in names and "paper_energy" in names
    for name in names:
        vlm.Scenario.builtin(name)
    assert vlm.Scenario.builtin("paper") == vlm.Scenario.paper()


@check
def sweep() -> None:
    import numpy as np

    import vlm

    sc = vlm.Scenario.paper().with_overrides({"duration_s": 0.5})
    r = vlm.sweep(sc, {"thruster.alpha1": np.array([0.046, 0.05])}, threads=2)
    assert list(r["error"]) == ["", ""], r["error"]
    assert r["mean_specific_impulse_s"].shape == (2,)


@check
def characterize() -> None:
    import vlm

    sheet = vlm.characterize(vlm.Scenario.paper(), on_times_s=[0.01, 0.05], duties=[0.5], tank_pressures_pa=[3e5])
    assert sheet.pulses["impulse_n_s"].shape == (1, 2)
    assert sheet.pulses["impulse_n_s"][0, 1] > sheet.pulses["impulse_n_s"][0, 0] > 0


@check
def linearize() -> None:
    import vlm

    lin = vlm.linearize(vlm.Scenario.paper(), duty=0.5)
    assert lin.A.shape[0] == lin.A.shape[1] == len(lin.state_names)
    assert lin.input_names[0] == "duty"


@check
def measured_compare_with_the_shipped_data() -> None:
    import vlm.measured  # explicitly: `import vlm` alone has its own check

    rows = vlm.measured.compare()
    assert [r["name"] for r in rows] == ["chip_5", "chip_7"]
    assert all(r["model_heater_power_w"] > r["loss_w"] for r in rows)


@check
def measured_compare_of_the_heater_half_with_flow_pressure_and_loss_only() -> None:
    import vlm.measured

    rows = vlm.measured.compare(
        [{"mass_flow_mg_s": 0.55, "inlet_pressure_bar": 4.8, "environmental_loss_w": 5.82}],
        results=["heater_power"],
    )
    assert 7.0 < rows[0]["model_heater_power_w"] < 7.5


@check
def required_heater_power() -> None:
    import vlm

    p = vlm.required_heater_power(0.55e-6, 4.8e5, 293.15, 5.82, None)
    assert abs(p["total_w"] - (p["loss_w"] + p["propellant_w"])) < 1e-12


@check
def sensitivity_help() -> None:
    p = subprocess.run([sys.executable, "-m", "vlm.sensitivity", "--help"], capture_output=True, text=True, check=False)
    assert p.returncode == 0 and "usage" in p.stdout.lower(), p.stderr


@check
def the_vlm_command_comes_with_the_package() -> None:
    vlm_cmd = Path(sys.executable).parent / "vlm"
    assert vlm_cmd.exists(), f"no {vlm_cmd}"
    p = subprocess.run([str(vlm_cmd), "--version"], capture_output=True, text=True, check=False)
    import vlm

    assert p.returncode == 0 and vlm.__version__ in p.stdout, (p.returncode, p.stdout, p.stderr)
    with tempfile.TemporaryDirectory() as d:
        text = subprocess.run([str(vlm_cmd), "scenario", "single_thruster_step"], capture_output=True, text=True, check=True).stdout
        Path(d, "step.json").write_text(text, encoding="utf-8")
        run = subprocess.run(
            [str(vlm_cmd), "run", "step.json", "-o", "step.mcap", "--json", "-q"],
            capture_output=True, text=True, check=False, cwd=d,
        )
        assert run.returncode == 0, run.stderr
        assert Path(d, "step.mcap").stat().st_size > 0
        bad = subprocess.run([str(vlm_cmd), "check", "nope.json"], capture_output=True, text=True, check=False, cwd=d)
        assert bad.returncode == 2 and "nope.json" in bad.stderr, (bad.returncode, bad.stderr)
        same = subprocess.run([sys.executable, "-m", "vlm", "--version"], capture_output=True, text=True, check=False)
        assert same.stdout == p.stdout


@check
def the_installed_command_builds_an_fmu_with_the_shipped_binary() -> None:
    import zipfile

    vlm_cmd = Path(sys.executable).parent / "vlm"
    with tempfile.TemporaryDirectory() as d:
        p = subprocess.run([str(vlm_cmd), "fmu", "-o", "paper.fmu"], capture_output=True, text=True, check=False, cwd=d)
        assert p.returncode == 0, p.stderr
        names = zipfile.ZipFile(Path(d, "paper.fmu")).namelist()
        assert "binaries/x86_64-linux/vlm_thrusters.so" in names and "modelDescription.xml" in names, names
        import ctypes

        # The binary loads outside Python's extension (no libpython symbols needed) and is FMI 3.0.
        import vlm

        binary = Path(str(vlm.__file__)).parent / "fmu" / "vlm_thrusters.so"
        version = ctypes.CDLL(str(binary)).fmi3GetVersion
        version.restype = ctypes.c_char_p
        assert version() == b"3.0"


def _missing_extras() -> None:
    import numpy as np

    import vlm
    import vlm.basilisk

    sc = vlm.Scenario.paper().with_overrides({"duration_s": 0.05})
    variants = {"thruster.alpha1": np.array([0.048])}
    expect_import_error("progress", lambda: vlm.sweep(sc, variants, progress=True))
    with tempfile.TemporaryDirectory() as d:
        expect_import_error("parquet", lambda: vlm.sweep(sc, variants, store=d))
    expect_import_error("dask", lambda: vlm.sweep(sc, variants, client=object()))
    expect_import_error("pandas", lambda: vlm.simulate(sc).to_pandas())
    lin = vlm.linearize(vlm.Scenario.paper(), duty=0.5)
    expect_import_error("scipy", lin.to_scipy)
    expect_import_error("control", lin.to_control)
    sheet = vlm.characterize(vlm.Scenario.paper(), on_times_s=[0.01], duties=[0.5], tank_pressures_pa=[3e5])
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "t.json")
        vlm.basilisk.write(sheet, path)
        doc = vlm.basilisk.read(path)
    expect_import_error("basilisk", lambda: vlm.basilisk.thruster_config(doc))
    expect_import_error("basilisk", lambda: vlm.basilisk.pulse_impulses(doc, [0.01], step_s=1e-3))
    expect_import_error("basilisk", lambda: vlm.basilisk.VlmThrusters)
    trace = vlm.calibration.Trace([0.0, 0.01], {"thruster0.thrust_n": [0.0, 0.0]}, {"thruster0.thrust_n": 1e-5})
    expect_import_error("scipy", lambda: vlm.calibrate(sc, trace, {"thruster.discharge_coefficient": (0.3, 1.0)}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkout", type=Path, required=True, help="the source tree, which must not be imported")
    ap.add_argument("--extras-missing", action="store_true", help="also check the missing extras' messages")
    ns = ap.parse_args()
    ARGS.checkout = ns.checkout.resolve()
    assert Path.cwd().resolve() != ARGS.checkout and ARGS.checkout not in Path.cwd().resolve().parents, (
        "run it from outside the checkout"
    )
    if ns.extras_missing:
        for module in ("tqdm", "pyarrow", "distributed", "pandas", "scipy", "control", "Basilisk"):
            assert importlib.util.find_spec(module) is None, f"{module} is installed: not a clean venv"
        CHECKS.append(("each_missing_extra_names_itself", _missing_extras))
    tally = Tally("smoke")
    for name, fn in CHECKS:
        tally.run(name, fn)
    return tally.close()


if __name__ == "__main__":
    raise SystemExit(main())
