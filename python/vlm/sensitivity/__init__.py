"""The paper's sensitivity analysis (Silva et al. 2018, Section III, Tables I and II).

Method, as in the paper: every combination of the minimum and maximum of each Table I
parameter (2^10 runs for the thruster model, 2^11 for the valve model) is run and compared
with the reference run (every parameter at its Table I reference value). The cost is the
output's deviation from the reference; Table II is the Spearman rank correlation between
each parameter and the change in the output; the worst case is the largest deviation.
The runs go through :func:`vlm.sweep`; the statistics use ``scipy.stats.spearmanr`` when
SciPy is installed and an equivalent average-rank correlation in numpy otherwise.

The runs (our choice; the paper does not say which scenario it used), see
:func:`reference_scenario`:

- one thruster (channel 0) under its closed valve loop, PI (38) with the model
  feed-forward, holding a thrust command of 1.0 mN for 3 s (the other three thrusters
  off), from a dry chamber; the thruster outputs are the means over the last second, from
  the integrated impulse and masses: thrust and specific impulse (impulse / (expelled
  mass g0)); the valve output is its mean mass flow over the whole run (the propellant
  drawn from the tank / 3 s). Over the last second alone the valve flow is the nozzle flow
  (held by the loop) plus the slow change of the liquid stored in the chamber; over the
  run it measures how fast the valve delivers. The valve study also reports the thrust
  over the last second, which shows the runs whose valve cannot hold the command;
- closed loop, as in the paper (its thrust moves by 0.1 % at most while its specific
  impulse moves by 2.8 %): the controller holds the thrust, so a parameter shows up in the
  specific impulse and the mass flow that the thrust costs;
- the heater delivers a constant power, equal to the power that holds the chip at its
  initial 400 K with the reference tau and K (eq. (23)). With the default set-point drive
  (which feeds forward the holding power computed from tau and K) tau and K would have no
  effect at all by construction;
- the linearisation coefficients are Table I's explicit values (alpha1 = 0.048, ...), and
  tau = 120 s, K = 30 K/(W s) (Table I's reference column, not the text's 119.5 and 28.5).

Table I lists N = 31 turns and R_c = 1 kOhm; its two rows are swapped (Table III:
N = 1000, R_c = 31 Ohm), so N and R_c vary by +-10 % around Table III's values.

``python -m vlm.sensitivity [--out DIR] [--threads N] [--quick] [--exhaust-temperature
saturation]`` prints Table II side by
side with the paper's values and writes ``sensitivity.md`` and ``sensitivity.json``.

The package, by concern: :mod:`~vlm.sensitivity.sampling` (Table I's parameters, the
outputs, the full factorial), :mod:`~vlm.sensitivity.runs` (the reference scenario, the
sweeps, a study's statistics), :mod:`~vlm.sensitivity.statistics` (rank correlation, worst
case), :mod:`~vlm.sensitivity.table` (Table II and the worst cases as Markdown and JSON);
this module re-exports their public names and holds the command.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence

from vlm.sensitivity import runs, sampling, statistics, table
from vlm.sensitivity.runs import *  # noqa: F403 - the package's front: each room's __all__
from vlm.sensitivity.sampling import *  # noqa: F403
from vlm.sensitivity.statistics import *  # noqa: F403
from vlm.sensitivity.table import *  # noqa: F403

__all__ = [
    *(n for n in sampling.__all__ if n != "FloatArray"),
    *runs.__all__,
    *statistics.__all__,
    *table.__all__,
    "main",
]


def main(argv: Sequence[str] | None = None, *, echo: Callable[[str], None] = print) -> int:
    """``python -m vlm.sensitivity``: runs the analysis, prints Table II, writes the files."""
    import argparse
    from pathlib import Path

    parser = argparse.ArgumentParser(
        prog="python -m vlm.sensitivity",
        description="The paper's sensitivity analysis (Table II): 2^10 thruster and 2^11 valve runs.",
    )
    parser.add_argument("--out", type=Path, default=Path("out/sensitivity"), help="output directory (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=None, help="worker threads (default: one per CPU)")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="three parameters per model (2^3 runs each)")
    parser.add_argument(
        "--exhaust-temperature",
        choices=("flow_consistent", "saturation"),
        default="flow_consistent",
        help="the chamber temperature in the exhaust velocity (2): implied by the flow term, or "
        "T_sat(p1) of (11) as the paper's literal reading (default: %(default)s)",
    )
    parser.add_argument(
        "--fast", action="store_true", help="fast stepping (integrator.stepping = \"fast\", docs/model.md §10c)"
    )
    args = parser.parse_args(argv)
    analysis = analyze(
        duration_s=args.duration,
        threads=args.threads,
        quick=args.quick,
        exhaust_temperature=args.exhaust_temperature,
        stepping="fast" if args.fast else "exact",
    )
    text = to_markdown(analysis)
    echo(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sensitivity.md").write_text(text, encoding="utf-8")
    (args.out / "sensitivity.json").write_text(json.dumps(to_json(analysis), indent=2) + "\n", encoding="utf-8")
    echo(f"wrote {args.out / 'sensitivity.md'} and {args.out / 'sensitivity.json'}")
    return 0
