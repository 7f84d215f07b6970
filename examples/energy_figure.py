"""The paper scenario with the chip's energy balance (``scenarios/paper_energy.json``):
thrust, specific impulse, chip temperature and electrical power of thruster 0 over the
thrust phase, against the paper's model (eq. (23)), as ``docs/figures/paper_energy.png``.

    python examples/energy_figure.py [--out out/paper_energy.png] [--duration 180]
                                     [--scenario my_energy.json]

The scenario is the built-in ``paper_energy`` (``vlm.Scenario.builtin``) unless a file is
given. docs/figures/paper_energy.png is ``--out docs/figures/paper_energy.png``. Needs the
vlm package, numpy and matplotlib (the ``plot`` extra).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import vlm


def runs(duration_s: float = 180.0, scenario: Path | None = None) -> tuple[vlm.Run, vlm.Run]:
    """The thrust phase under the energy balance and under eq. (23)."""
    energy = vlm.Scenario.builtin("paper_energy") if scenario is None else vlm.Scenario.from_file(scenario)
    energy = energy.with_overrides({"duration_s": duration_s})
    paper = vlm.Scenario.paper().with_overrides({"duration_s": duration_s})
    print(f"simulating {duration_s:g} s with the energy balance and with (23) ...", flush=True)
    return vlm.simulate(energy, log_rate_hz=100.0), vlm.simulate(paper, log_rate_hz=100.0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/paper_energy.png"), help="the PNG (default: %(default)s)")
    ap.add_argument("--duration", type=float, default=180.0, help="simulated s (default: the thrust phase, 180)")
    ap.add_argument("--scenario", type=Path, help="an energy-balance scenario file (default: the built-in paper_energy)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    energy, paper = runs(args.duration, args.scenario)
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for run, label, style in ((energy, "energy balance", "-"), (paper, "paper (23)", "--")):
        s = run.signals
        ax[0].plot(run.t, s["thruster0.thrust_n"] * 1e3, style, label=label)
        ax[1].plot(run.t, s["thruster0.specific_impulse_s"], style, label=label)
        ax[2].plot(run.t, s["thruster0.chip_temperature_k"], style, label=label)
        ax[3].plot(run.t, s["thruster0.heater_power_w"], style, label=f"heater, {label}")
    # The coil's V i at the recorder's samples (period starts, where the current has just
    # begun to rise) says little of its mean: the summary's per-period energy does.
    coil_w = energy.summary["energy"]["thrusters"][0]["mean_coil_power_w"]
    ax[3].axhline(coil_w, linestyle=":", color="gray", label=f"coil, run mean {coil_w:.2f} W")
    ax[0].set_ylabel("thrust (mN)")
    ax[1].set_ylabel("Isp (s)")
    ax[1].set_ylim(90, 110)
    ax[2].set_ylabel("chip temperature (K)")
    ax[3].set_ylabel("power (W)")
    ax[3].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle("Thruster 0, thrust phase of the paper scenario: energy balance against (23)")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
