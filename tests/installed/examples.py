"""Runs every script of ``examples/`` against the installed package, from the current
directory (outside the checkout), with a short duration where the full one is long. Called by
``tests/installed/run.sh`` with the clean venv's Python, after the extras are installed.

    python tests/installed/examples.py --checkout /path/to/clone

A script of ``examples/`` missing from :data:`RUNS` is a failure, so that a new example is
run too. The closing line is ``examples: N passed, M failed``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

#: Each example's arguments here, and what it must write (relative to the working directory).
RUNS: dict[str, tuple[list[str], list[str]]] = {
    "design_valve_pi.py": ([], []),
    "energy_figure.py": (["--duration", "5", "--out", "energy.png"], ["energy.png"]),
    "monte_carlo_dispersion.py": (["--runs", "8", "--duration", "20", "--plot", "dispersion.png"], ["dispersion.png"]),
    # 200 s: the thrust phase and the first slew, so that every figure has data.
    "paper_figures.py": (["--out", "figures", "--duration", "200"], ["figures/fig7_thrust_isp_propellant.png", "figures/fig8_attitude.png"]),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkout", type=Path, required=True)
    args = ap.parse_args()
    scripts = sorted(p.name for p in (args.checkout / "examples").glob("*.py"))
    passed = failed = 0
    for name in sorted(set(scripts) - set(RUNS)):
        failed += 1
        print(f"FAIL {name}: not in tests/installed/examples.py's RUNS")
    for name in scripts:
        if name not in RUNS:
            continue
        argv, outputs = RUNS[name]
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, str(args.checkout / "examples" / name), *argv], check=False)
        missing = [o for o in outputs if not Path(o).is_file()]
        if p.returncode != 0 or missing:
            failed += 1
            print(f"FAIL {name} {' '.join(argv)}: exit code {p.returncode}, missing {missing}", flush=True)
        else:
            passed += 1
            print(f"ok   {name} {' '.join(argv)} in {time.perf_counter() - t0:.1f} s", flush=True)
    print(f"examples: {passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
