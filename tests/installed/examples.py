"""Runs every script of ``examples/`` against the installed package, from the current
directory (outside the checkout), with a short duration where the full one is long. Called by
``tests/installed/run.sh`` with the clean venv's Python, after the extras are installed.

    python tests/installed/examples.py --checkout /path/to/clone

A script of ``examples/`` missing from :data:`RUNS` is a failure, so that a new example is
run too. The closing line is ``examples: N passed, M failed``.
"""

from __future__ import annotations

import argparse
import functools
import subprocess
import sys
from pathlib import Path

from tally import Tally  # beside this script

#: Each example's arguments here, and what it must write (relative to the working directory).
RUNS: dict[str, tuple[list[str], list[str]]] = {
    "basilisk_cosim.py": (["--duration", "5", "--out", "cosim.png"], ["cosim.png"]),
    "calibrate_thrust_stand.py": (["--duration", "3", "--out", "calibration.png"], ["calibration.png"]),
    "design_valve_pi.py": ([], []),
    "energy_figure.py": (["--duration", "5", "--out", "energy.png"], ["energy.png"]),
    "monte_carlo_dispersion.py": (["--runs", "8", "--duration", "20", "--plot", "dispersion.png"], ["dispersion.png"]),
    # 200 s: the thrust phase and the first slew, so that every figure has data.
    "python_controller.py": (["--duration", "5", "--out", "controller.png"], ["controller.png"]),
    "paper_figures.py": (["--out", "figures", "--duration", "200"], ["figures/fig7_thrust_isp_propellant.png", "figures/fig8_attitude.png"]),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkout", type=Path, required=True)
    args = ap.parse_args()
    scripts = sorted(p.name for p in (args.checkout / "examples").glob("*.py"))
    tally = Tally("examples")
    for name in sorted(set(scripts) - set(RUNS)):
        tally.fail(name, "not in tests/installed/examples.py's RUNS")
    for name in scripts:
        if name in RUNS:
            argv, outputs = RUNS[name]
            tally.run(f"{name} {' '.join(argv)}", functools.partial(run_example, args.checkout, name, argv, outputs))
    return tally.close()


def run_example(checkout: Path, name: str, argv: list[str], outputs: list[str]) -> None:
    p = subprocess.run([sys.executable, str(checkout / "examples" / name), *argv], check=False)
    missing = [o for o in outputs if not Path(o).is_file()]
    if p.returncode != 0 or missing:
        raise RuntimeError(f"exit code {p.returncode}, missing {missing}")

if __name__ == "__main__":
    raise SystemExit(main())
