#!/usr/bin/env python3
"""The paper's figures from the vlm Python module (Silva et al. 2018, Figs. 3, 7 and 8, and
a valve loop at PWM resolution).

Usage:
    python examples/paper_figures.py [--out DIR] [--duration S]   (default DIR: out/figures)
    python examples/paper_figures.py --out docs/figures

Needs the vlm package, numpy and matplotlib (the ``plot`` extra: ``pip install
'vlm-propulsion[plot]'``). Runs, on the built-in scenario ``vlm.Scenario.paper()``:

- the paper scenario at 20 Hz, 600 s (``--duration``: a shorter run, e.g. for a quick look);
- a 0.6 s valve-detail run: 0.25 mN at 0 s, 0.75 mN at 0.3 s on all four loops, sampled at
  200 Hz and at every PWM edge;

and writes ``fig3_linearisation.png`` (the linearisations against the exact curves),
``fig7_thrust_isp_propellant.png`` (total thrust, specific impulse, propellant in the tank),
``fig8_attitude.png`` (attitude angles against the commands), ``valve_step.png`` (one valve's
voltage and duty, current, plunger position, flow and thrust around a thrust step) and
``chamber.png`` (channel 0's chamber over the thrust sequence): the figures of
docs/validation.md (``--out docs/figures``).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import vlm
from vlm.saturation import antoine_temperature, linearize

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as e:  # pragma: no cover - depends on the environment
    raise SystemExit("paper_figures.py needs matplotlib: pip install matplotlib") from e

DPI = 120
G0 = 9.80665
ATTITUDE_START_S = 180.0
P_S_PA = 3e5  # the paper's linearisation point, 3 bar
# The values the paper quotes (Section II-B).
PAPER_COEFFS = {"alpha1": 0.048, "beta1": 626.99, "alpha2": 0.0023, "beta2": 62.17}
CHANNELS = 4


def vline_attitude(ax):
    ax.axvline(ATTITUDE_START_S, color="0.35", linestyle="--", linewidth=1.0)


def fig3_linearisation(out: Path) -> None:
    p = np.linspace(1e5, 5e5, 401)
    t = antoine_temperature(p)
    lin = linearize(P_S_PA)
    a1, b1, a2, b2 = lin["alpha1"], lin["beta1"], lin["alpha2"], lin["beta2"]
    exact1, lin1 = p / np.sqrt(t), a1 * p + b1
    exact2, lin2 = p / t, a2 * p + b2
    err1 = (lin1 - exact1) / exact1 * 100.0
    err2 = (lin2 - exact2) / exact2 * 100.0
    p_bar = p / 1e5

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True, height_ratios=[2, 2, 1.4])
    ax = axes[0]
    ax.plot(p_bar, exact1, color="C0", label=r"exact $p/\sqrt{T(p)}$ (Antoine)")
    ax.plot(p_bar, lin1, color="C3", linestyle="--",
            label=rf"linear $\alpha_1 p + \beta_1$, $\alpha_1$={a1:.5f}, $\beta_1$={b1:.2f}")
    ax.set_ylabel(r"$p/\sqrt{T}$  (Pa K$^{-1/2}$)")
    ax.set_title(r"(a) $p/\sqrt{T}$ and its linearisation at $p_s$ = 3 bar", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[1]
    ax.plot(p_bar, exact2, color="C0", label=r"exact $p/T(p)$ (Antoine)")
    ax.plot(p_bar, lin2, color="C3", linestyle="--",
            label=rf"linear $\alpha_2 p + \beta_2$, $\alpha_2$={a2:.7f}, $\beta_2$={b2:.3f}")
    ax.set_ylabel(r"$p/T$  (Pa K$^{-1}$)")
    ax.set_title(r"(b) $p/T$ and its linearisation at $p_s$ = 3 bar", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[2]
    ax.plot(p_bar, err1, color="C0", label=r"(a) $p/\sqrt{T}$")
    ax.plot(p_bar, err2, color="C1", label=r"(b) $p/T$")
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    ax.set_ylabel("rel. error (%)")
    ax.set_xlabel("pressure p (bar)")
    ax.set_title("(c) relative error of the linearisations, (linear - exact)/exact", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.axvline(P_S_PA / 1e5, color="0.6", linestyle=":", linewidth=1.0)
    fig.tight_layout()
    fig.savefig(out / "fig3_linearisation.png", dpi=DPI)
    plt.close(fig)

    i1, i2 = int(np.argmax(np.abs(err1))), int(np.argmax(np.abs(err2)))
    print(f"Taylor coefficients at {P_S_PA / 1e5:g} bar (vlm.saturation.linearize; paper's in brackets):")
    print(f"  alpha1 = {a1:.6g} [{PAPER_COEFFS['alpha1']}]  beta1 = {b1:.6g} [{PAPER_COEFFS['beta1']}]")
    print(f"  alpha2 = {a2:.6g} [{PAPER_COEFFS['alpha2']}]  beta2 = {b2:.6g} [{PAPER_COEFFS['beta2']}]")
    print(f"  max |rel. error| p/sqrt(T): {abs(err1[i1]):.2f} % at {p_bar[i1]:.2f} bar")
    print(f"  max |rel. error| p/T:       {abs(err2[i2]):.2f} % at {p_bar[i2]:.2f} bar")


def total(s: dict[str, np.ndarray], field: str) -> np.ndarray:
    return sum(s[f"thruster{c}.{field}"] for c in range(CHANNELS))


def fig7_thrust_isp_propellant(run: vlm.Run, out: Path) -> None:
    t, s = run.t, run.signals
    thrust = s["total_thrust_n"]
    m3 = total(s, "nozzle_mass_flow_kg_s")
    with np.errstate(divide="ignore", invalid="ignore"):
        isp = np.where(thrust > 1e-6, thrust / (m3 * G0), np.nan)
    # Eq. (7) is undefined before any propellant has left (the recorder gives 0 there).
    mean_isp = np.where(s["mean_specific_impulse_s"] > 0.0, s["mean_specific_impulse_s"], np.nan)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax = axes[0]
    ax.plot(t, thrust * 1e3, color="C0", linewidth=0.8)
    ax.set_ylabel("total thrust (mN)")
    ax = axes[1]
    ax.plot(t, isp, color="C0", linewidth=0.8, label=r"instantaneous $\sum F / (g_0 \sum \dot m_3)$")
    ax.plot(t, mean_isp, color="C3", linewidth=1.2, label="cumulative, eq. (7)")
    ax.set_ylabel("specific impulse (s)")
    lo = min(np.nanmin(isp), np.nanmin(mean_isp))
    hi = max(np.nanmax(isp), np.nanmax(mean_isp))
    span = hi - lo
    ax.set_ylim(lo - 0.1 * span, hi + 0.45 * span)  # headroom for the legend
    ax.legend(loc="upper center", ncol=2, fontsize=8)
    ax = axes[2]
    ax.plot(t, s["tank.propellant_kg"] * 1e3, color="C0")
    ax.set_ylabel("propellant in tank (g)")
    ax.set_xlabel("time (s)")
    ax.ticklabel_format(axis="y", useOffset=False)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        vline_attitude(ax)
    axes[0].set_title("Paper scenario: thrust sequence to 180 s, attitude control from 180 s (dashed)",
                      fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "fig7_thrust_isp_propellant.png", dpi=DPI)
    plt.close(fig)


def fig8_attitude(run: vlm.Run, out: Path) -> None:
    sel = run.t >= ATTITUDE_START_S - 5.0
    t, s = run.t[sel], run.signals
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for ax, name in zip(axes, ["roll", "pitch", "yaw"]):
        ax.plot(t, s[f"attitude.euler_deg.{name}"][sel], color="C0", label=name)
        ax.plot(t, s[f"attitude.target_euler_deg.{name}"][sel], color="red", linestyle="--", linewidth=1.0,
                label="commanded")
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("Attitude (ZYX Euler angles) under the PD law (37), paper gains", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "fig8_attitude.png", dpi=DPI)
    plt.close(fig)


def coil_time_constant_s(sc: vlm.Scenario) -> float:
    """L/R_c with L(x = 0) of eq. (27) (the plunger's few micrometres change it by ~0.1 %)."""
    v = sc.get("valve")
    a_sol = math.pi * v["solenoid_diameter_m"] ** 2 / 4.0
    num = v["turns"] ** 2 * 4e-7 * math.pi * a_sol * v["iron_strip_length_m"]
    den = v["iron_strip_length_m"] * v["initial_air_gap_m"] + v["solenoid_diameter_m"] * v["side_air_gap_m"] / 4.0
    return float(num / den / v["coil_resistance_ohm"])


def reconstruct_current(t_s, volts, amps, tau_s, r_ohm, n=40):
    """The RL response between samples (voltage held from each sample to the next):
    i(t) = V/R + (i_k - V/R) exp(-(t - t_k)/tau). Returns (t, i) and the largest mismatch
    with the next recorded sample, A (a check on the reconstruction)."""
    ts, is_, mismatch = [], [], 0.0
    for k in range(len(t_s) - 1):
        tt = np.linspace(t_s[k], t_s[k + 1], n, endpoint=False)
        i_inf = volts[k] / r_ohm
        ts.append(tt)
        is_.append(i_inf + (amps[k] - i_inf) * np.exp(-(tt - t_s[k]) / tau_s))
        i_end = i_inf + (amps[k] - i_inf) * np.exp(-(t_s[k + 1] - t_s[k]) / tau_s)
        mismatch = max(mismatch, abs(i_end - amps[k + 1]))
    ts.append(t_s[-1:])
    is_.append(amps[-1:])
    return np.concatenate(ts), np.concatenate(is_), mismatch


def valve_step(run: vlm.Run, out: Path) -> None:
    s = run.signals
    # Channels whose PWM edges coincide are recorded once; keep the first of any repeats.
    keep = np.concatenate([[True], np.diff(run.t) > 0.0])
    t_ms = run.t[keep] * 1e3
    sel = (t_ms >= 250.0) & (t_ms <= 500.0)
    t_ms = t_ms[sel]

    def sig(name: str) -> np.ndarray:
        return s[name][keep][sel]

    fig, axes = plt.subplots(5, 1, figsize=(8, 8.5), sharex=True)
    ax = axes[0]
    ax.plot(t_ms, sig("valve0.voltage_v"), color="C0", drawstyle="steps-post", linewidth=0.8, label="coil voltage")
    ax.set_ylabel("coil voltage\n(V)")
    ax.set_ylim(-1, 18.0)  # headroom for the legend
    ax.set_yticks([0, 6, 12])
    # The PI's duty of each period (set at the period start, held to its end); the axes
    # are aligned so that a duty of 1 is at the supply voltage.
    twin = ax.twinx()
    supply = float(run.scenario.get("valve.supply_voltage_v"))
    twin.plot(t_ms, sig("valve0.duty"), color="C1", drawstyle="steps-post", linewidth=1.2, label="PWM duty (right axis)")
    twin.set_ylim(-1.0 / supply, 18.0 / supply)
    twin.set_yticks([0.0, 0.5, 1.0])
    twin.set_ylabel("duty", color="C1")
    twin.tick_params(axis="y", colors="C1")
    lines = ax.get_lines() + twin.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper center", ncol=2, fontsize=7, framealpha=0.9)
    ax = axes[1]
    tau = coil_time_constant_s(run.scenario)
    r_ohm = float(run.scenario.get("valve.coil_resistance_ohm"))
    tc, ic, mismatch = reconstruct_current(t_ms / 1e3, sig("valve0.voltage_v"), sig("valve0.current_a"), tau, r_ohm)
    print(f"valve_step: coil L/R = {tau * 1e3:.3f} ms; current reconstruction mismatch {mismatch * 1e3:.3f} mA")
    ax.plot(tc * 1e3, ic, color="C0", linewidth=0.8, label=f"between samples: RL response, L/R = {tau * 1e3:.2f} ms")
    ax.plot(t_ms, sig("valve0.current_a"), "o", color="C1", markersize=2.0, label="recorded (PWM edges)")
    ax.set_ylabel("coil current\n(A)")
    ax.set_ylim(-0.03, 0.52)
    ax.legend(loc="upper right", ncol=2, fontsize=7)
    ax = axes[2]
    ax.plot(t_ms, sig("valve0.plunger_position_m") * 1e6, color="C0", linewidth=0.8)
    ax.set_ylabel("plunger\nposition (µm)")
    ax = axes[3]
    ax.plot(t_ms, sig("valve0.mass_flow_kg_s") * 1e6, color="C0", linewidth=0.8)
    ax.set_ylabel("valve flow\n(mg/s)")
    ax = axes[4]
    ax.plot(t_ms, sig("thruster0.thrust_n") * 1e3, color="C0", label="thrust")
    ax.plot(t_ms, sig("thruster0.thrust_command_n") * 1e3, color="red", linestyle="--", linewidth=1.0,
            drawstyle="steps-post", label="command")
    ax.set_ylabel("thrust\n(mN)")
    ax.set_xlabel("time (ms)")
    ax.legend(loc="lower right", fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.axvline(300.0, color="0.5", linestyle=":", linewidth=1.0)
    axes[0].set_title("Channel 0 valve loop, thrust step 0.25 -> 0.75 mN at 300 ms "
                      "(samples at PWM edges, 200 Hz)", fontsize=10)
    fig.align_ylabels(axes)
    fig.tight_layout()
    fig.savefig(out / "valve_step.png", dpi=DPI)
    plt.close(fig)


def chamber(run: vlm.Run, out: Path) -> None:
    sel = run.t < ATTITUDE_START_S
    t, s = run.t[sel], run.signals
    fig = plt.figure(figsize=(8, 8.5), layout="constrained")
    gs = fig.add_gridspec(4, 2, height_ratios=[1, 1, 1, 1.3])
    axes = [fig.add_subplot(gs[0, :])]
    axes += [fig.add_subplot(gs[k, :], sharex=axes[0]) for k in (1, 2)]
    axes[0].plot(t, s["thruster0.chamber_pressure_pa"][sel] / 1e5, color="C0", linewidth=0.8)
    axes[0].set_ylabel("chamber pressure\n(bar)")
    axes[1].plot(t, s["thruster0.chamber_liquid_kg"][sel] * 1e6, color="C0", linewidth=0.8)
    axes[1].set_ylabel("chamber liquid\n(mg)")
    ax = axes[2]
    ax.plot(t, s["thruster0.thrust_n"][sel] * 1e3, color="C0", linewidth=0.8, label="thrust")
    ax.plot(t, s["thruster0.thrust_command_n"][sel] * 1e3, color="red", linestyle="--", linewidth=1.0,
            drawstyle="steps-post", label="command")
    ax.set_ylabel("thrust\n(mN)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    for ax in axes[:2]:
        ax.tick_params(labelbottom=False)
    axes[0].set_title("Channel 0 chamber over the thrust sequence (paper scenario, 0-180 s)", fontsize=10)
    # Zooms on a step into the wet regime and a step down out of it.
    for col, (t0, label) in enumerate([(20.0, "step up 0.5 -> 1.0 mN"), (60.0, "step down 1.25 -> 0.75 mN")]):
        ax = fig.add_subplot(gs[3, col])
        z = (run.t >= t0 - 0.3) & (run.t <= t0 + 2.2)
        tz = run.t[z] - t0
        ax.plot(tz, s["thruster0.thrust_n"][z] * 1e3, color="C0", marker=".", markersize=3, linewidth=0.8,
                label="thrust")
        ax.plot(tz, s["thruster0.thrust_command_n"][z] * 1e3, color="red", linestyle="--", linewidth=1.0,
                drawstyle="steps-post", label="command")
        ax.set_xlabel(f"time after {t0:g} s (s)")
        ax.set_ylabel("thrust (mN)")
        ax.set_title(f"zoom: {label}", fontsize=9)
        ax.grid(True, alpha=0.3)
        twin = ax.twinx()
        twin.plot(tz, s["thruster0.chamber_liquid_kg"][z] * 1e6, color="C2", linewidth=1.0, label="chamber liquid")
        twin.set_ylabel("liquid (mg)", color="C2")
        twin.tick_params(axis="y", colors="C2")
        lines = ax.get_lines() + twin.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], loc="center right", fontsize=7)
    fig.align_ylabels(axes)
    fig.savefig(out / "chamber.png", dpi=DPI)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/figures"), help="output directory (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated s of the paper run (default: %(default)s)")
    args = parser.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    fig3_linearisation(out)

    t0 = time.perf_counter()
    print(f"simulating the paper scenario ({args.duration:g} s) ...", flush=True)
    paper = vlm.simulate(vlm.Scenario.paper().with_overrides({"duration_s": args.duration}), log_rate_hz=20.0)
    s = paper.summary
    print(f"paper scenario: {paper.summary['simulated_time_s']:g} s simulated in {time.perf_counter() - t0:.1f} s; "
          f"impulse {s['total_impulse_n_s']:.4f} N s, propellant used {s['propellant_used_kg'] * 1e3:.4f} g, "
          f"mean Isp {s['mean_specific_impulse_s']:.2f} s")
    fig7_thrust_isp_propellant(paper, out)
    fig8_attitude(paper, out)
    chamber(paper, out)

    detail = vlm.Scenario.paper().with_overrides(
        {
            "name": "valve_detail",
            "duration_s": 0.6,
            "commands": [
                {"kind": "thrust", "at_s": 0.0, "thrust_n": [0.25e-3] * 4},
                {"kind": "thrust", "at_s": 0.3, "thrust_n": [0.75e-3] * 4},
            ],
            "recorder.pwm_edges": True,
        }
    )
    valve_step(vlm.simulate(detail, log_rate_hz=200.0), out)
    for name in ["fig3_linearisation", "fig7_thrust_isp_propellant", "fig8_attitude", "valve_step", "chamber"]:
        print(f"wrote {out / (name + '.png')}")


if __name__ == "__main__":
    main()
