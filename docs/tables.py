#!/usr/bin/env python3
"""The numbers of docs/validation.md and docs/model.md, computed from the code.

Usage (from the workspace root, with the vlm module built: ``make build-python``):

    .venv/bin/python docs/tables.py --check   # exit 1 with a diff if a committed number differs
    .venv/bin/python docs/tables.py --write   # rewrite the generated regions in place
    .venv/bin/python docs/tables.py --list    # print every generated value by name

The Markdown marks what this script owns:

    <!-- generated: NAME -->            a table or paragraph: the markers on lines of their
    ...                                 own, the content between them (blank lines around it)
    <!-- end generated -->

    ... is <!-- generated: NAME -->1.5 %<!-- end generated --> of ...   a value in a sentence

Everything between a pair of markers is replaced; text outside them is left alone. A NAME
in a document that this script does not produce, or a value that no document uses, is an
error, so that a deleted marker does not go unnoticed. A few statements in the prose around
the values (that the critically damped gains meet the 20 s requirement, for instance) are
checked too: if one no longer holds the script says which and exits 1, since the sentence
has to be rewritten by hand.

Runs (each once; every value is derived from these):

- the paper scenario, ``vlm.Scenario.paper()``, 600 s, samples at 20 Hz;
- the same with the critically damped attitude gains (``AttitudePd::CRITICALLY_DAMPED``);
- 4 s of a 0.5 mN step with the paper's valve gains (``ThrustPiParams::PAPER``);
- the 0.6 s valve-detail run of the figures (0.25 mN, then 0.75 mN at 0.3 s; 200 Hz and
  every PWM edge);
- the paper scenario's first 200 s integrated fully coupled (``integrator.coupling =
  "coupled"``) at rtol 1e-9, and partitioned at rtol 1e-9 (the partitioned run at the default
  rtol 1e-6 is the paper run's first 200 s): validation.md §7.

Rounding: values are printed to the digits the tables have always shown. Times that the
simulation resolves to the 5 ms PWM period are rounded as whole periods (half up), so that
a time such as 0.185 s does not print as 0.18 or 0.19 depending on the float's last bit.
The mass-balance error, round-off of a few units in the last place, is printed as the power
of ten it stays below. Nothing from the wall clock (``wall_time_s``, ``real_time_factor``)
is printed.
"""

from __future__ import annotations

import argparse
import difflib
import math
import re
import sys
import time
from dataclasses import dataclass
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

import vlm
from vlm.saturation import antoine_temperature, linearize

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "docs" / "validation.md", ROOT / "docs" / "model.md"]

G0 = 9.80665
CHANNELS = 4
ATTITUDE_START_S = 180.0
P_S_PA = 3e5
# The values the paper quotes (Section II-B), as printed (their digits matter).
PAPER_COEFFS = {"alpha1": "0.048", "beta1": "626.99", "alpha2": "0.0023", "beta2": "62.17"}
# AttitudePd::CRITICALLY_DAMPED: k_r = sqrt(2 k_p I) per axis, to 4 digits.
CRITICAL_KR = [4.472e-4, 7.746e-4, 3.536e-4]
# The span of the coupled-reference comparison (validation.md §7), s.
COUPLED_SPAN_S = 200.0
# ThrustPiParams::PAPER.
PAPER_VALVE_CONTROL = {
    "kp_v_n": 200.0,
    "ki_v_n_s": 9500.0,
    "bias_v": 0.0,
    "model_feedforward": False,
    "anti_windup": True,
    "integral_limit_v": None,
}
# The paper's requirements (Section V).
ATTITUDE_RESPONSE_LIMIT_S = 20.0
VALVE_RISE_LIMIT_S = 0.1
VALVE_OVERSHOOT_LIMIT = 0.2
# A chamber holding less liquid than this is dry (what is left after boil-off is round-off).
WET_KG = 1e-10
SAMPLE_RATE_HZ = 20.0

Array = npt.NDArray[np.float64]

# A marker quoted in backticks (as in validation.md's "How to regenerate") is not one.
MARKER = re.compile(
    r"(?<!`)<!-- generated: (?P<name>[A-Za-z0-9_.-]+) -->(?P<body>.*?)(?<!`)<!-- end generated -->", re.S
)


# ---- formatting ----------------------------------------------------------------------


def sig(x: float, digits: int) -> str:
    """`digits` significant digits, positional notation."""
    if x == 0.0:
        return "0"
    decimals = max(digits - 1 - math.floor(math.log10(abs(x))), 0)
    return f"{x:.{decimals}f}"


def sci(x: float, digits: int) -> str:
    """Scientific notation as the docs write it: 3.98e4, 6.1e3."""
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def ticks(t_s: float, f_pwm_hz: float) -> Decimal:
    """A time the simulation resolves to the PWM period, as an exact decimal of periods."""
    return Decimal(round(t_s * f_pwm_hz)) / Decimal(repr(f_pwm_hz))


def period_time(t_s: float, f_pwm_hz: float, decimals: int) -> str:
    q = Decimal(1).scaleb(-decimals)
    return str(ticks(t_s, f_pwm_hz).quantize(q, rounding=ROUND_HALF_UP))


def percent(fraction: float, decimals: int = 1) -> str:
    return "0" if fraction == 0.0 else f"{fraction * 100:.{decimals}f} %"


def small_fraction(fraction: float) -> str:
    """An overshoot that may be round-off: 0, below 1e-6, or a percentage."""
    if fraction == 0.0:
        return "0"
    if fraction < 1e-6:
        return "< 1e-6"
    return percent(fraction)


def power_of_ten_above(x: float) -> str:
    if x == 0.0:
        return "0"
    return f"1e{math.floor(math.log10(x)) + 1}"


def mn(thrust_n: float) -> str:
    """A commanded thrust in mN as the docs write it: 0, 0.25, 1.0, 1.25."""
    v = thrust_n * 1e3
    return "0" if v == 0.0 else (f"{v:.1f}" if round(v, 1) == round(v, 2) else f"{v:.2f}")


def int_range(lo: float, hi: float) -> str:
    return f"{math.floor(lo)}-{math.ceil(hi)}"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ---- the runs ------------------------------------------------------------------------


@dataclass
class Runs:
    paper: vlm.Run
    critical: vlm.Run
    paper_valve_gains: vlm.Run
    valve_detail: vlm.Run
    coupled: vlm.Run
    partitioned_tight: vlm.Run
    seconds: dict[str, float]


def simulate_all() -> Runs:
    paper_sc = vlm.Scenario.paper()
    seconds: dict[str, float] = {}

    def run(name: str, sc: vlm.Scenario, rate_hz: float) -> vlm.Run:
        t0 = time.perf_counter()
        r = vlm.simulate(sc, log_rate_hz=rate_hz)
        seconds[name] = time.perf_counter() - t0
        return r

    paper = run("paper", paper_sc, SAMPLE_RATE_HZ)
    critical = run(
        "critically damped",
        paper_sc.with_overrides({"name": "crit", "attitude_control.gains.kr": CRITICAL_KR}),
        SAMPLE_RATE_HZ,
    )
    pi_paper = run(
        "paper valve gains",
        paper_sc.with_overrides(
            {
                "name": "pi_paper",
                "duration_s": 4.0,
                "valve_control": PAPER_VALVE_CONTROL,
                "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.5e-3] * CHANNELS}],
            }
        ),
        paper_sc.get("valve.pwm_frequency_hz"),
    )
    detail = run(
        "valve detail",
        paper_sc.with_overrides(
            {
                "name": "valve_detail",
                "duration_s": 0.6,
                "commands": [
                    {"kind": "thrust", "at_s": 0.0, "thrust_n": [0.25e-3] * CHANNELS},
                    {"kind": "thrust", "at_s": 0.3, "thrust_n": [0.75e-3] * CHANNELS},
                ],
                "recorder.pwm_edges": True,
            }
        ),
        200.0,
    )
    first_200 = paper_sc.with_overrides({"duration_s": COUPLED_SPAN_S, "integrator.rtol": 1e-9})
    coupled = run("coupled", first_200.with_overrides({"integrator.coupling": "coupled"}), SAMPLE_RATE_HZ)
    tight = run("partitioned rtol 1e-9", first_200, SAMPLE_RATE_HZ)
    return Runs(paper, critical, pi_paper, detail, coupled, tight, seconds)


# ---- the values ----------------------------------------------------------------------


class Values:
    """Generated text by name, and the prose statements that failed their check."""

    def __init__(self) -> None:
        self.text: dict[str, str] = {}
        self.failed_claims: list[str] = []

    def __setitem__(self, name: str, text: str) -> None:
        assert name not in self.text, name
        self.text[name] = text

    def claim(self, holds: bool, where: str, statement: str) -> None:
        if not holds:
            self.failed_claims.append(f"{where}: no longer true: {statement}")


def at(t: Array, x: Array, time_s: float) -> float:
    """The sample at `time_s` (the last one at or before it)."""
    i = int(np.searchsorted(t, time_s + 1e-9, side="right")) - 1
    return float(x[i])


def fig3(v: Values) -> None:
    lin = linearize(P_S_PA)
    coeffs = {k: float(lin[k]) for k in ("alpha1", "beta1", "alpha2", "beta2")}
    rows = []
    units = {"alpha1": "K^-1/2", "beta1": "Pa K^-1/2", "alpha2": "K^-1", "beta2": "Pa K^-1"}
    for name, quoted in PAPER_COEFFS.items():
        derived = coeffs[name]
        paper = float(quoted)
        digits = len(quoted.replace(".", "").lstrip("0"))
        if float(sig(derived, digits)) == paper:
            agreement = f"to the {digits} digits quoted"
        else:
            k = next(k for k in range(1, 16) if float(sig(derived, k)) != float(sig(paper, k)))
            nth = {1: "1st", 2: "2nd", 3: "3rd"}.get(k, f"{k}th")
            agreement = f"differs in the {nth} digit ({sig(abs(derived - paper) / paper * 100, 2)} %)"
        rows.append([name, f"{sig(derived, 5)} {units[name]}", quoted, agreement])
    v["fig3_coefficients"] = table(["coefficient", "derived (printed A, B, C)", "paper", "agreement"], rows)

    p = np.linspace(1e5, 5e5, 401)
    temp = antoine_temperature(p)
    a1, b1, a2, b2 = coeffs["alpha1"], coeffs["beta1"], coeffs["alpha2"], coeffs["beta2"]
    rows = []
    for label, exact, linear in [
        ("`p/sqrt(T)` vs `alpha1 p + beta1`", p / np.sqrt(temp), a1 * p + b1),
        ("`p/T` vs `alpha2 p + beta2`", p / temp, a2 * p + b2),
    ]:
        err = np.abs((linear - exact) / exact)
        i = int(np.argmax(err))
        rows.append([label, f"{err[i] * 100:.1f} %", f"{p[i] / 1e5:g} bar"])
    v["fig3_errors"] = table(["over 1-5 bar (401 points)", "max relative error", "where"], rows)


@dataclass
class Hold:
    """One thrust command of the thrust sequence and how long it holds."""

    at_s: float
    end_s: float
    thrust_n: float


def thrust_holds(sc: vlm.Scenario) -> list[Hold]:
    cmds = sc.get("commands")
    thrust = [c for c in cmds if c["kind"] == "thrust"]
    starts = [float(c["at_s"]) for c in cmds]
    holds = []
    for c in thrust:
        later = [s for s in starts if s > c["at_s"]]
        end = min(later) if later else float(sc.duration_s)
        assert len(set(c["thrust_n"])) == 1, "the paper's thrust sequence commands all four alike"
        holds.append(Hold(float(c["at_s"]), end, float(c["thrust_n"][0])))
    return holds


def fig7(v: Values, runs: Runs) -> dict[float, dict[str, float]]:
    """Section 2. Returns the steady state at each thrust level (for other sections)."""
    run = runs.paper
    s, t, summ = run.signals, run.t, run.summary
    sc = run.scenario
    dt = 1.0 / SAMPLE_RATE_HZ
    initial_kg = float(sc.get("tank.initial_propellant_kg"))
    used = float(summ["propellant_used_kg"])
    tank_180 = at(t, s["tank.propellant_kg"], ATTITUDE_START_S)
    used_thrust_phase = initial_kg - tank_180
    used_attitude_phase = used - used_thrust_phase
    duration = float(summ["simulated_time_s"])
    mb = float(summ["mass_balance_relative_error"])
    rows = [
        ["total impulse, four thrusters", f"{summ['total_impulse_n_s']:.4f} N s"],
        [
            "propellant used (drawn from the tank)",
            f"{used * 1e3:.4f} g ({used_thrust_phase * 1e3:.4f} g in 0-{ATTITUDE_START_S:g} s, "
            f"{used_attitude_phase * 1e3:.4f} g in {ATTITUDE_START_S:g}-{duration:g} s)",
        ],
        ["specific impulse of the run, eq. (7)", f"{summ['mean_specific_impulse_s']:.2f} s"],
        [
            "largest total thrust (at a sample)",
            f"{summ['max_total_thrust_n'] * 1e3:.2f} mN (4 × 1.25 mN plus the step overshoot)",
        ],
        [
            "tank pressure, start → end",
            f"{sc.get('tank.initial_pressure_pa') / 1e5:.3f} → "
            f"{summ['final_tank_pressure_pa'] / 1e5:.3f} bar",
        ],
        [
            "propellant in the tank, start → end",
            f"{initial_kg * 1e3:.3f} → {summ['final_tank_propellant_kg'] * 1e3:.3f} g",
        ],
        [
            "mass balance `|initial - (tank + chambers + expelled)| / initial`",
            f"< {power_of_ten_above(mb)} (round-off)" if mb > 0.0 else "0",
        ],
    ]
    v["fig7_summary"] = table([f"quantity (paper scenario, {duration:g} s)", "value"], rows)
    v["mass_balance_bound"] = power_of_ten_above(mb)

    # Steady state at each level: the sample before the end of the level's first hold.
    total_m3 = np.sum([s[f"thruster{c}.nozzle_mass_flow_kg_s"] for c in range(CHANNELS)], axis=0)
    steady: dict[float, dict[str, float]] = {}
    for h in thrust_holds(sc):
        if h.thrust_n > 0.0 and h.thrust_n not in steady:
            te = h.end_s - dt
            steady[h.thrust_n] = {
                "p_bar": at(t, s["thruster0.chamber_pressure_pa"], te) / 1e5,
                "isp_s": at(t, s["total_thrust_n"], te) / (G0 * at(t, total_m3, te)),
                "liquid_mg": at(t, s["thruster0.chamber_liquid_kg"], te) * 1e6,
            }
    levels = sorted(steady)
    v["steady_isp"] = table(
        ["thrust per thruster", *(f"{mn(f)} mN" for f in levels)],
        [
            ["chamber pressure", *(f"{steady[f]['p_bar']:.2f} bar" for f in levels)],
            ["Isp", *(f"{steady[f]['isp_s']:.1f} s" for f in levels)],
        ],
    )
    lo, hi = levels[0], levels[-1]
    v["steady_p_lowest"] = f"{steady[lo]['p_bar']:.2f} bar"
    v["steady_isp_lowest"] = f"{steady[lo]['isp_s']:.1f} s"
    v["steady_p_highest"] = f"{steady[hi]['p_bar']:.2f} bar"

    # Prose and the lifetime table.
    v["propellant_used_pct"] = f"{used / initial_kg * 100:.1f} %"
    v["propellant_thrust_phase_pct"] = f"{used_thrust_phase / used * 100:.0f} %"
    mean_rate = used / duration
    attitude_rate = used_attitude_phase / (duration - ATTITUDE_START_S)
    max_thrust = float(sc.get("attitude_control.max_thrust_n"))
    isp_max = steady[max_thrust]["isp_s"]
    full_rate = CHANNELS * max_thrust / (G0 * isp_max)
    g = f"{initial_kg * 1e3:g} g"
    v["lifetime"] = table(
        ["consumption rate", "rate", f"{g} lasts"],
        [
            [
                f"mean over the {duration:g} s scenario",
                f"{mean_rate * 1e6:.3f} mg/s",
                f"{sci(initial_kg / mean_rate, 3)} s ≈ {initial_kg / mean_rate / 3600:.0f} h",
            ],
            [
                f"attitude phase only ({ATTITUDE_START_S:g}-{duration:g} s)",
                f"{attitude_rate * 1e6:.4f} mg/s",
                f"≈ {initial_kg / attitude_rate / 3600:.0f} h "
                f"≈ {initial_kg / attitude_rate / 86400:.1f} days",
            ],
            [
                f"all four at {mn(max_thrust)} mN continuously (Isp {isp_max:.1f} s)",
                f"{full_rate * 1e6:.2f} mg/s",
                f"≈ {sci(initial_kg / full_rate, 2)} s ≈ {initial_kg / full_rate / 3600:.1f} h",
            ],
        ],
    )
    v["propellant_impulse"] = f"{sig(initial_kg * summ['mean_specific_impulse_s'] * G0, 2)} N s"

    # Section 6: the chamber gas at the two wet levels.
    wet = [f for f in levels if steady[f]["liquid_mg"] * 1e-6 > WET_KG]
    p_wet = [f"{steady[f]['p_bar']:.1f}" for f in wet]
    t_wet = [f"{float(antoine_temperature(steady[f]['p_bar'] * 1e5)):.0f}" for f in wet]
    v["wet_levels_p"] = " and ".join(p_wet)
    v["wet_levels_t"] = " and ".join(t_wet)
    v["wet_range_p"] = f"{p_wet[0]}-{p_wet[-1]}"
    v["wet_range_t"] = f"{t_wet[0]}-{t_wet[-1]}"
    v["vaporisation_max_mg_s"] = f"{max_thrust / (G0 * isp_max) * 1e6:.1f} mg/s"
    return steady


def describe_attitude(cmd: dict[str, Any], before: dict[str, float]) -> str:
    angles = {k: float(cmd[f"{k}_deg"]) for k in ("roll", "pitch", "yaw")}
    if all(a == 0.0 for a in angles.values()):
        return "back to 0"
    changed = [f"{k} {a:g}°" for k, a in angles.items() if a != before[k]]
    prefix = "" if all(a == 0.0 for a in before.values()) else "+ "
    return prefix + ", ".join(changed)


def fig8(v: Values, runs: Runs) -> None:
    run = runs.paper
    f_pwm = float(run.scenario.get("valve.pwm_frequency_hz"))
    cmds = [c for c in run.scenario.get("commands") if c["kind"] == "attitude"]
    responses = run.summary["attitude_responses"]
    assert [r["at_s"] for r in responses] == [c["at_s"] for c in cmds]
    rows = []
    before = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0}
    for c, r in zip(cmds, responses):
        rows.append(
            [
                f"{r['at_s']:g} s ({describe_attitude(c, before)})",
                f"{r['initial_error_deg']:.1f}°",
                f"{period_time(r['response_time_s'], f_pwm, 1)} s",
                f"{period_time(r['settling_time_s'], f_pwm, 1)} s",
                small_fraction(r["overshoot"]),
                f"{r['final_error_deg']:.3f}°",
            ]
        )
        before = {k: float(c[f"{k}_deg"]) for k in before}
    v["attitude_paper_gains"] = table(
        ["command at", "initial error", "90 % response", "2 % settling", "overshoot", "error at end of hold"],
        rows,
    )
    resp = [float(r["response_time_s"]) for r in responses]
    settle = [float(r["settling_time_s"]) for r in responses]
    v["attitude_response_range"] = f"{int_range(min(resp), max(resp))} s"
    v["attitude_settling_range"] = f"{int_range(min(settle), max(settle))} s"
    v.claim(
        max(r["overshoot"] for r in responses) == 0.0,
        "validation.md §3, model.md §8",
        "the paper's attitude gains give no overshoot",
    )
    v.claim(
        min(resp) > ATTITUDE_RESPONSE_LIMIT_S,
        "validation.md §3, model.md §8",
        "the paper's attitude gains miss the 20 s response requirement",
    )

    crit = runs.critical.summary["attitude_responses"]
    rows = [
        [
            f"{r['at_s']:g} s",
            f"{period_time(r['response_time_s'], f_pwm, 1)} s",
            f"{period_time(r['settling_time_s'], f_pwm, 1)} s",
            small_fraction(r["overshoot"]),
        ]
        for r in crit
    ]
    v["attitude_critically_damped"] = table(
        ["command at", "90 % response", "2 % settling", "overshoot"], rows
    )
    v.claim(
        max(float(r["response_time_s"]) for r in crit) < ATTITUDE_RESPONSE_LIMIT_S,
        "validation.md §3, model.md §8",
        "the critically damped gains meet the 20 s response requirement",
    )

    # Cross-coupling of the Euler angles while another axis slews.
    t, s = run.t, run.signals
    starts = [float(c["at_s"]) for c in cmds] + [float(run.summary["simulated_time_s"])]

    def during(k: int) -> npt.NDArray[np.bool_]:
        return (t >= starts[k]) & (t < starts[k + 1])

    yaw_slew, pitch_slew = during(2), during(1)
    v["euler_roll_max"] = f"{s['attitude.euler_deg.roll'][yaw_slew].max():.1f}°"
    v["euler_pitch_max"] = f"{s['attitude.euler_deg.pitch'][yaw_slew].max():.1f}°"
    v["euler_yaw_min"] = f"{s['attitude.euler_deg.yaw'][pitch_slew].min():.2f}°"


def settled_after(t: Array, thrust: Array, start_s: float, end_s: float, ref_n: float, band: float) -> str:
    """Time after `start_s` from which every sample up to `end_s` (exclusive) is within
    `band` of the reference `ref_n` ("—" for a reference of 0)."""
    if ref_n == 0.0:
        return "—"
    sel = (t >= start_s) & (t < end_s)
    ts, err = t[sel], np.abs(thrust[sel] - ref_n) / ref_n
    outside = np.nonzero(err > band)[0]
    if len(outside) == 0:
        return "0"
    if outside[-1] == len(ts) - 1:
        return f"> {ts[-1] - start_s:.2g} s"
    return f"{ts[outside[-1] + 1] - start_s:.2f} s"


def valve_loops(v: Values, runs: Runs, steady: dict[float, dict[str, float]]) -> None:
    run = runs.paper
    t, s, sc = run.t, run.signals, run.scenario
    f_pwm = float(sc.get("valve.pwm_frequency_hz"))
    dt = 1.0 / SAMPLE_RATE_HZ
    steps = {float(st["at_s"]): st for st in run.summary["valve_steps"] if st["channel"] == 0}
    liquid, thrust = s["thruster0.chamber_liquid_kg"], s["thruster0.thrust_n"]
    rows = []
    dry: list[dict[str, Any]] = []
    into_wet: list[dict[str, Any]] = []
    wet_wet: list[dict[str, Any]] = []
    out_of_wet: list[dict[str, Any]] = []
    within: list[float] = []
    residual: list[float] = []
    for h in thrust_holds(sc):
        st = steps[h.at_s]
        wet_before = h.at_s > 0.0 and at(t, liquid, h.at_s - dt) > WET_KG
        wet_after = at(t, liquid, h.end_s - dt) > WET_KG
        if h.at_s == 0.0:
            regime = "from a dry, evacuated chamber"
        else:
            regime = {
                (False, False): "dry",
                (False, True): "dry → wet",
                (True, True): "wet → wet",
                (True, False): "wet → dry",
            }[(wet_before, wet_after)]
        group = {(False, False): dry, (False, True): into_wet, (True, True): wet_wet, (True, False): out_of_wet}
        group[(wet_before, wet_after)].append(st)
        if wet_after and st["to_n"] > st["from_n"]:
            residual.append(abs(at(t, thrust, h.at_s + 0.5) - h.thrust_n) / h.thrust_n)
        rise = st["rise_time_s"]
        settled = settled_after(t, thrust, h.at_s, h.end_s, h.thrust_n, 0.01)
        if settled.endswith(" s") and not settled.startswith(">"):
            within.append(float(settled[:-2]))
        rows.append(
            [
                f"{h.at_s:g} s",
                f"{mn(st['from_n'])} → {mn(st['to_n'])} mN",
                regime,
                "never" if rise is None else f"{period_time(rise, f_pwm, 3)} s",
                percent(st["overshoot"]),
                settled,
            ]
        )

    # The valve-detail row: rise and overshoot from the samples at every PWM edge.
    d = runs.valve_detail
    keep = np.concatenate([[True], np.diff(d.t) > 0.0])
    td, fd = d.t[keep], d.signals["thruster0.thrust_n"][keep]
    cmds = [c for c in d.scenario.get("commands") if c["kind"] == "thrust"]
    t_step, f0, f1 = float(cmds[1]["at_s"]), float(cmds[0]["thrust_n"][0]), float(cmds[1]["thrust_n"][0])
    after = td > t_step
    first = int(np.argmax(fd[after] >= f0 + 0.9 * (f1 - f0)))
    detail_rise = float(td[after][first] - t_step)
    detail_overshoot = max(float(fd[after].max()) - f1, 0.0) / (f1 - f0)
    detail_end = float(d.summary["simulated_time_s"])
    rows.append(
        [
            f"valve-detail run, {t_step:g} s",
            f"{mn(f0)} → {mn(f1)} mN",
            "dry",
            f"{detail_rise:.3f} s (PWM-edge samples)",
            percent(detail_overshoot),
            settled_after(td, fd, t_step, math.inf, f1, 0.01),
        ]
    )
    v["valve_steps"] = table(["at", "step", "regime", "rise time", "overshoot", "within 1 % after"], rows)

    def rises(group: list[dict[str, Any]]) -> list[float]:
        return [float(st["rise_time_s"]) for st in group if st["rise_time_s"] is not None]

    def rise_range(group: list[dict[str, Any]]) -> str:
        r = rises(group)
        lo, hi = period_time(min(r), f_pwm, 3), period_time(max(r), f_pwm, 3)
        return f"{lo} s" if lo == hi else f"{lo}-{hi} s"

    # Three regimes (validation.md §4) and model.md §8.
    dry_rise = max(rises(dry))
    dry_overshoot = max(float(st["overshoot"]) for st in dry)
    v["dry_rise_max"] = f"{period_time(dry_rise, f_pwm, 3)} s"
    v["dry_overshoot_max"] = f"{math.ceil(dry_overshoot * 100)} %"
    v.claim(
        len(rises(dry)) == len(dry)
        and dry_rise < VALVE_RISE_LIMIT_S
        and dry_overshoot < VALVE_OVERSHOOT_LIMIT,
        "validation.md §4, model.md §8",
        "every step within the dry regime meets the valve-loop requirement",
    )
    v["into_wet_rise_range"] = rise_range(into_wet + wet_wet)
    up_wet = sorted(into_wet + wet_wet, key=lambda st: st["at_s"])
    v["up_wet_steps"] = " and ".join(
        f"{period_time(st['rise_time_s'], f_pwm, 3)} s ({mn(st['from_n'])} -> {mn(st['to_n'])} mN"
        + (f", {percent(st['overshoot'], 0)} overshoot)" if st in wet_wet else ")")
        for st in up_wet
        if st["from_n"] > 0.0
    )
    v["wet_wet_overshoot"] = "; ".join(f"{percent(st['overshoot'])} at {st['at_s']:g} s" for st in wet_wet)
    v.claim(
        all(VALVE_OVERSHOOT_LIMIT * 0.9 < st["overshoot"] < VALVE_OVERSHOOT_LIMIT for st in wet_wet),
        "validation.md §4",
        "the wet → wet step's overshoot is just under the 20 % limit",
    )
    v["out_of_wet_rise_range"] = rise_range(out_of_wet)
    v["out_of_wet_undershoot"] = " and ".join(f"{st['overshoot'] * 100:.0f} %" for st in out_of_wet)
    v.claim(
        all(float(st["rise_time_s"]) > 5 * VALVE_RISE_LIMIT_S for st in out_of_wet),
        "validation.md §4, model.md §3",
        "steps down out of the wet regime wait for the boil-off, far beyond 0.1 s",
    )
    levels = sorted(f for f in steady if steady[f]["liquid_mg"] * 1e-6 > WET_KG)
    v["wet_liquid"] = ", ".join(f"{steady[f]['liquid_mg']:.2f} mg at {mn(f)} mN" for f in levels)
    v["wet_liquid_highest"] = f"{steady[levels[-1]]['liquid_mg']:.2f} mg at {mn(levels[-1])} mN"

    # Residual error after the fast rise.
    lo_pct, hi_pct = f"{min(residual) * 100:.1f}", f"{max(residual) * 100:.1f}"
    v["residual_wet_range"] = f"{lo_pct} %" if lo_pct == hi_pct else f"{lo_pct}-{hi_pct} %"
    v["residual_detail"] = f"{abs(float(fd[-1]) - f1) / f1 * 100:.1f} %"
    v["residual_detail_after"] = f"{detail_end - t_step:g} s"
    v["within_range"] = f"{math.floor(min(within) * 10) / 10:.1f}-{math.ceil(max(within) * 10) / 10:.1f} s"

    # The valve-detail run: the coil current between PWM-edge samples, the plunger ripple.
    ds = d.signals
    x_end = ds["valve0.plunger_position_m"][keep][td >= detail_end - 0.1]
    v["plunger_ripple"] = f"±{(x_end.max() - x_end.min()) / 2 * 1e6:.2f} µm"
    tau = coil_time_constant_s(d.scenario)
    r_ohm = float(d.scenario.get("valve.coil_resistance_ohm"))
    window = (td >= 0.25) & (td <= 0.5)
    volts, amps, tw = ds["valve0.voltage_v"][keep][window], ds["valve0.current_a"][keep][window], td[window]
    i_inf = volts[:-1] / r_ohm
    predicted = i_inf + (amps[:-1] - i_inf) * np.exp(-np.diff(tw) / tau)
    v["current_mismatch"] = f"{np.abs(predicted - amps[1:]).max() * 1e3:.2f} mA"

    # The paper's valve gains.
    pp = runs.paper_valve_gains
    st0 = next(st for st in pp.summary["valve_steps"] if st["channel"] == 0)
    rise0 = st0["rise_time_s"]
    v["paper_gains_rise"] = "never" if rise0 is None else f"{period_time(rise0, f_pwm, 2)} s"
    v["paper_gains_overshoot"] = (
        "no overshoot" if st0["overshoot"] == 0.0 else f"{percent(st0['overshoot'])} overshoot"
    )
    flow = pp.signals["valve0.mass_flow_kg_s"]
    first_flow = int(np.argmax(flow > 0.0))
    # The sample at the start of the period in which the valve first opened.
    v["paper_gains_opening_duty"] = f"{pp.signals['valve0.duty'][max(first_flow - 1, 0)]:.2f}"
    v.claim(
        st0["rise_time_s"] is None or st0["rise_time_s"] > 10 * VALVE_RISE_LIMIT_S,
        "validation.md §4, model.md §8",
        "the paper's valve gains are slow (the reason for the retuned default)",
    )


def coil_time_constant_s(sc: vlm.Scenario) -> float:
    """L/R_c with L(x = 0) of eq. (27), as in examples/paper_figures.py."""
    v = sc.get("valve")
    a_sol = math.pi * v["solenoid_diameter_m"] ** 2 / 4.0
    num = v["turns"] ** 2 * 4e-7 * math.pi * a_sol * v["iron_strip_length_m"]
    den = v["iron_strip_length_m"] * v["initial_air_gap_m"] + v["solenoid_diameter_m"] * v["side_air_gap_m"] / 4.0
    return float(num / den / v["coil_resistance_ohm"])


def coupled_reference(v: Values, runs: Runs) -> None:
    """Section 7: partitioned stepping against the fully coupled integration (the test
    `partitioned_stepping_agrees_with_the_fully_coupled_integration` bounds the same
    numbers)."""
    ref = runs.coupled
    n = len(ref.t)

    def differences(run: vlm.Run) -> list[float]:
        # The partitioned run's samples over [0, 200] s (the paper run is longer).
        t = run.t[:n]
        assert np.array_equal(t, ref.t), "the runs sample at the same times"

        def final(r: vlm.Run, name: str) -> float:
            return float(r.signals[name][n - 1])

        d_impulse = abs(final(run, "total_impulse_n_s") / final(ref, "total_impulse_n_s") - 1.0)
        m0 = float(ref.signals["tank.propellant_kg"][0])
        used_ref = m0 - final(ref, "tank.propellant_kg")
        d_prop = abs((m0 - final(run, "tank.propellant_kg")) / used_ref - 1.0)
        q = np.stack([run.signals[f"attitude.quaternion.{a}"][:n] for a in "wxyz"])
        q_ref = np.stack([ref.signals[f"attitude.quaternion.{a}"] for a in "wxyz"])
        dot = np.clip(np.abs(np.sum(q * q_ref, axis=0)), 0.0, 1.0)
        d_att = float(np.max(np.degrees(2.0 * np.arccos(dot))))
        p = np.stack([run.signals[f"thruster{c}.chamber_pressure_pa"][:n] for c in range(CHANNELS)])
        p_ref = np.stack([ref.signals[f"thruster{c}.chamber_pressure_pa"] for c in range(CHANNELS)])
        d_p = float(np.max(np.abs(p - p_ref)) / np.max(p_ref))
        tc = np.stack([run.signals[f"thruster{c}.chip_temperature_k"][:n] for c in range(CHANNELS)])
        tc_ref = np.stack([ref.signals[f"thruster{c}.chip_temperature_k"] for c in range(CHANNELS)])
        d_t = float(np.max(np.abs(tc - tc_ref)))
        return [d_impulse, d_prop, d_att, d_p, d_t]

    rows = []
    for label, run in (("1e-6 (the default)", runs.paper), ("1e-9", runs.partitioned_tight)):
        d = differences(run)
        rows.append([label] + [sci(x, 2) if x > 0.0 else "0" for x in d])
    v["coupled_table"] = table(
        [
            "partitioned run, rtol",
            "total impulse (relative)",
            "propellant used (relative)",
            "attitude, largest at a sample (deg)",
            "chamber pressure, largest (of its maximum)",
            "chip temperature, largest (K)",
        ],
        rows,
    )


def measured_data(v: Values) -> None:
    """Section 9: the model against the measured chips shipped with the package (vlm/data/measured_chips.json)."""
    import vlm.measured

    rows = vlm.measured.compare()
    heater = vlm.Scenario.paper().get("thruster.heater")
    g_w_k = 1.0 / (heater["gain_k_w_s"] * heater["time_constant_s"])
    power_rows = []
    flow_rows = []
    for r in rows:
        t = r["temperature_k"]
        loss_23 = g_w_k * ((t if t is not None else 423.0) - heater["ambient_temperature_k"])
        power_rows.append(
            [
                r["name"],
                f"{r['inlet_pressure_pa'] / 1e5:.2f}",
                f"{r['mass_flow_kg_s'] * 1e6:.2f}",
                f"{r['loss_w']:.2f}",
                f"{r['model_liquid_w']:.3f} + {r['model_latent_w']:.3f} + {r['model_superheat_w']:.3f}",
                f"{r['model_heater_power_w']:.2f}",
                f"{r['heater_power_w']:.2f}",
                f"{r['heater_power_error'] * 100:+.1f} %",
                f"{loss_23:.3f}" + ("" if t is not None else " (at 423 K)"),
            ]
        )
        flow_rows.append(
            [
                r["name"],
                f"{r['throat_area_m2'] * 1e12:.0f}",
                f"{r['inlet_pressure_pa'] / 1e5:.2f}",
                f"{r['model_mass_flow_kg_s'] * 1e6:.2f}",
                f"{r['mass_flow_kg_s'] * 1e6:.2f}",
                f"{r['mass_flow_ratio']:.2f}",
                f"{r['pressure_for_measured_flow_pa'] / 1e5:.2f}",
            ]
        )
    v["measured_power"] = table(
        [
            "chip",
            "inlet pressure (bar)",
            "measured flow (mg/s)",
            "measured loss (W)",
            "model: liquid + latent + superheat (W)",
            "model heater power (W)",
            "measured heater power (W)",
            "model - measured",
            "loss (23) implies (W)",
        ],
        power_rows,
    )
    v["measured_flow"] = table(
        [
            "chip",
            "throat area (um^2)",
            "inlet pressure (bar)",
            "model flow at that pressure (mg/s)",
            "measured flow (mg/s)",
            "model / measured",
            "chamber pressure the model needs for the measured flow (bar)",
        ],
        flow_rows,
    )
    by = {r["name"]: r for r in rows}
    v["measured_power_best"] = f"{abs(by['chip_5']['heater_power_error']) * 100:.1f} %"
    v["measured_power_worst"] = f"{abs(by['chip_7']['heater_power_error']) * 100:.1f} %"
    v["measured_flow_ratio_range"] = (
        f"{min(r['mass_flow_ratio'] for r in rows):.1f}-{max(r['mass_flow_ratio'] for r in rows):.1f}"
    )
    c5, c7 = by["chip_5"], by["chip_7"]
    gap_w = c7["heater_power_w"] - c7["model_heater_power_w"]
    g_chip_w_k = c5["loss_w"] / (c5["temperature_k"] - heater["ambient_temperature_k"])
    v["measured_power_gap"] = f"{gap_w:.2f} W"
    v["measured_gap_per_kg"] = f"{gap_w / c7['mass_flow_kg_s'] / 1e6:.1f} MJ/kg"
    v["measured_loss_conductance"] = f"{g_chip_w_k:.3f} W/K"
    v["measured_hotter"] = f"{gap_w / g_chip_w_k:.0f} K"
    v["measured_loss_ratio"] = f"{by['chip_5']['loss_w'] / (g_w_k * (by['chip_5']['temperature_k'] - heater['ambient_temperature_k'])):.0f}"


def energy_balance(v: Values) -> None:
    """Section 10: the chip temperature's dip and recovery after the thrust steps under the
    energy balance (scenarios/paper_energy.json, the thrust phase)."""
    import numpy as np

    sc = vlm.Scenario.from_file(ROOT / "scenarios" / "paper_energy.json").with_overrides({"duration_s": 180.0})
    run = vlm.simulate(sc, log_rate_hz=100.0)
    t = run.t
    temp = run.signals["thruster0.chip_temperature_k"]
    power = run.signals["thruster0.heater_power_w"]
    thrust = run.signals["thruster0.thrust_command_n"]
    rows = []
    edges = [0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0, 180.0]
    set_k = sc.get("heater_drive.temperature_k")
    for a, b in zip(edges[:-1], edges[1:]):
        m = (t >= a) & (t < b)
        before = float(np.interp(a - 0.01, t, temp)) if a > 0 else float(temp[0])
        low = int(np.argmin(temp[m]))
        end = float(temp[m][-1])
        # Recovery: from the lowest point to within 0.1 K of the level the window ends at.
        after = np.where(np.abs(temp[m][low:] - end) <= 0.1)[0]
        recovery = float(t[m][low + int(after[0])] - t[m][low]) if after.size else float("nan")
        rows.append(
            [
                f"{a:.0f}",
                mn(float(thrust[m][-1])),
                f"{before:.2f}",
                f"{float(temp[m][low]):.2f}",
                f"{float(t[m][low]) - a:.2f}",
                f"{recovery:.2f}",
                f"{end:.2f}",
                f"{set_k - end:.2f}",
                f"{float(power[m][-1]):.2f}",
            ]
        )
    v["energy_dips"] = table(
        [
            "step at (s)",
            "to (mN)",
            "T before (K)",
            "lowest T (K)",
            "lowest after (s)",
            "recovery to 0.1 K (s)",
            "T at the end (K)",
            "below set point (K)",
            "heater power at the end (W)",
        ],
        rows,
    )
    e = run.summary["energy"]
    t0 = e["thrusters"][0]
    v["energy_balance_error"] = sci(e["balance_relative_error"], 1)
    v["energy_coil_share"] = f"{t0['coil_energy_j'] / (t0['coil_energy_j'] + t0['heater_energy_j']) * 100:.0f} %"
    v["energy_propellant_share"] = f"{t0['propellant_heat_j'] / t0['heater_energy_j'] * 100:.0f} %"
    v["energy_per_impulse"] = f"{e['energy_per_impulse_j_n_s'] / 1e3:.1f} kJ per N s"
    paper = vlm.simulate(vlm.Scenario.paper().with_overrides({"duration_s": 180.0}), log_rate_hz=None).summary
    v["energy_isp_change"] = f"{(run.summary['mean_specific_impulse_s'] / paper['mean_specific_impulse_s'] - 1) * 100:+.2f} %"


LIN_DUTY = 0.5
LIN_STEP_AT_S = 0.5


def _lin_duty_run(sc: vlm.Scenario, steps: list[tuple[float, float]], duration_s: float = 1.0) -> vlm.Run:
    cmds: list[dict[str, Any]] = [{"kind": "duty", "at_s": 0.0, "duty": [LIN_DUTY, 0.0, 0.0, 0.0]}]
    cmds += [{"kind": "duty", "at_s": a, "duty": [d, 0.0, 0.0, 0.0]} for a, d in steps]
    return vlm.simulate(sc.with_overrides({"duration_s": duration_s, "commands": cmds}), log_rate_hz=200.0)


def linearisation(v: Values) -> None:
    """Section 11: vlm.linearize's channel model against eq. (23), (15), (20) and duty steps
    of the simulator; the attitude plant against the simulator; the PI design example."""
    import importlib
    import importlib.util

    sc = vlm.Scenario.paper()
    m = vlm.linearize(sc, duty=LIN_DUTY)
    iy = {n: i for i, n in enumerate(m.output_names)}
    v["lin_thrust"] = f"{m.y0[iy['mean_thrust_n']] * 1e3:.3f} mN"
    v["lin_pressure"] = f"{m.y0[iy['mean_chamber_pressure_pa']] / 1e5:.2f} bar"
    eig = sorted(np.linalg.eigvals(m.A), key=lambda z: -abs(z))
    v["lin_eigenvalues"] = ", ".join(
        (
            f"{z.real:.3f} ± {abs(z.imag):.3f}i"
            if z.imag > 0
            else (f"{z.real:.6f}" if z.real > 0.999 else f"{z.real:.3g}")
        )
        for z in eig
        if z.imag >= 0
    )
    v["lin_halving"] = sci(m.step_halving_change, 1)
    entries = np.array(m.extra["step_halving"])
    # The largest is the current's (row 1) dependence on the duty (column 5); the rest.
    v.claim(
        bool(entries[1, 5] == entries.max()),
        "validation.md §11, model.md §10b",
        "the largest step-halving change is the coil current's dependence on the duty",
    )
    entries[1, 5] = 0.0
    v["lin_halving_rest"] = sci(float(entries.max()), 1)
    v["lin_residual"] = power_of_ten_above(max(m.fixed_point_residual, 1e-16))
    again = vlm.linearize(sc, duty=LIN_DUTY, relative_step=4e-3)
    big = np.abs(np.hstack([m.A, m.B])).max(axis=1, keepdims=True)
    v["lin_step4"] = sci(float(np.max(np.abs(np.hstack([again.A - m.A, again.B - m.B])) / big)), 1)
    # Eq. (23) on a zero-order hold.
    k, tau, t = 28.5, 119.5, m.dt or 0.0
    err23 = max(
        abs(m.A[4, 4] / np.exp(-t / tau) - 1),
        abs(m.B[4, 1] / (k * tau * (1 - np.exp(-t / tau))) - 1),
    )
    g = m.dc_gain()
    v["lin_dc_temperature"] = f"{g[iy['chip_temperature_k'], 1]:.1f} K/W"
    v["lin_eq23_error"] = sci(err23, 1)
    lin = linearize(P_S_PA)
    gamma = np.sqrt(1.33 / 461.5 * (2 / 2.33) ** (2.33 / 0.33))
    ratio = g[iy["mean_nozzle_mass_flow_kg_s"], 0] / g[iy["mean_chamber_pressure_pa"], 0] / (2e-9 * gamma)
    v["lin_alpha1"] = f"{ratio:.5f}"
    v["lin_alpha1_error"] = sci(abs(ratio / lin["alpha1"] - 1), 1)
    alpha2 = 461.5 / (4e-9 * m.C[iy["chamber_pressure_pa"], 3])
    v["lin_alpha2"] = f"{alpha2:.6f}"
    v["lin_alpha2_error"] = sci(abs(alpha2 / lin["alpha2"] - 1), 1)
    # Duty steps against the simulator: +dd and -dd, each minus the run without a step.
    base = _lin_duty_run(sc, [])
    k0 = int(round(LIN_STEP_AT_S / t))
    rows = []
    for dd in (0.005, 0.01, 0.02, 0.04):
        up = _lin_duty_run(sc, [(LIN_STEP_AT_S, LIN_DUTY + dd)])
        dn = _lin_duty_run(sc, [(LIN_STEP_AT_S, LIN_DUTY - dd)])
        a = up.signals["thruster0.thrust_n"][k0:] - base.signals["thruster0.thrust_n"][k0:]
        b = dn.signals["thruster0.thrust_n"][k0:] - base.signals["thruster0.thrust_n"][k0:]
        ln = m.step("duty", dd, len(a))[:, iy["thrust_n"]]
        sc_ = float(np.abs(a).max())
        rows.append(
            [
                f"{dd:g}",
                f"{sc_ * 1e6:.2f}",
                percent(float(np.abs(a - ln).max()) / sc_, 2),
                percent(float(np.abs(-b - ln).max()) / sc_, 2),
                percent(float(np.abs(0.5 * (a - b) - ln).max()) / sc_, 3),
                percent(float(np.abs(0.5 * (a + b)).max()) / sc_, 2),
            ]
        )
    v["lin_steps"] = table(
        [
            "duty step",
            "largest thrust change (µN)",
            "error, step up",
            "error, step down",
            "error against the odd part",
            "even part (second order)",
        ],
        rows,
    )
    # The period-mean thrust (the impulse differenced) after +0.005, and the steady state
    # before the step with the tank pressure's fall through the model's own DC gain.
    up = _lin_duty_run(sc, [(LIN_STEP_AT_S, LIN_DUTY + 0.005)])
    fm = np.diff(up.signals["total_impulse_n_s"] - base.signals["total_impulse_n_s"])[k0:] / t
    lm = m.step("duty", 0.005, len(fm))[:, iy["mean_thrust_n"]]
    v["lin_mean_error"] = percent(float(np.abs(fm - lm).max() / np.abs(fm).max()), 2)
    j = iy["mean_thrust_n"]
    mean0 = float(np.diff(base.signals["total_impulse_n_s"])[k0 - 1] / t)
    dp_t = float(base.signals["tank.pressure_pa"][k0 - 1] - m.u0[2])
    v["lin_tank_drop"] = f"{-dp_t:.0f} Pa"
    v["lin_steady_error"] = sci(abs(mean0 / (m.y0[j] + g[j, 2] * dp_t) - 1), 1)
    v["lin_steady_shift"] = sci(abs(mean0 / m.y0[j] - 1), 1)
    # The attitude plant against the simulator: thruster 0 fired open loop for 1 s.
    att = vlm.linearize(sc, plant="attitude")
    signal: Any = importlib.import_module("scipy.signal")
    ad, bd, *_ = signal.cont2discrete((att.A, att.B, att.C, att.D), t, method="zoh")
    f = np.diff(base.signals["total_impulse_n_s"]) / t
    x = np.zeros(6)
    xs = [x]
    for fk in f:
        x = ad @ x + bd[:, 0] * fk
        xs.append(x)
    pred = np.array(xs)
    w = np.stack([base.signals[f"attitude.rate_rad_s.{a}"] for a in "xyz"], axis=1)
    v["lin_att_rate"] = sci(float(np.abs(w[:, 1:] - pred[:, 4:]).max() / np.abs(w).max()), 1)
    v["lin_att_roll"] = f"{np.abs(w[:, 0]).max() / np.abs(w).max() * 100:.2f} %"
    # The PI design example.
    spec = importlib.util.spec_from_file_location("design_valve_pi", ROOT / "examples" / "design_valve_pi.py")
    assert spec is not None and spec.loader is not None
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        out = example.main([])
    v["pi_gains"] = f"K_p = {out['kp_v_n']:.0f} V/N, K_i = {out['ki_v_n_s']:.0f} V/(N s)"
    v["pi_margins"] = (
        f"{out['phase_margin_deg']:.1f}° phase margin, {out['gain_margin_db']:.1f} dB gain margin, "
        f"crossover {out['crossover_rad_s']:.0f} rad/s"
    )
    v["pi_duty0"] = f"{out['duty0']:.4f}"
    v["pi_rise"] = (
        f"{out['rise_time_predicted_s'] * 1e3:.0f} ms predicted and {out['rise_time_simulated_s'] * 1e3:.0f} ms in vlm"
    )
    v["pi_overshoot"] = (
        f"{out['overshoot_predicted'] * 100:.1f} % predicted and {out['overshoot_simulated'] * 100:.1f} % in vlm"
    )
    v["pi_deviation"] = percent(out["max_deviation"], 2)
    v["pi_paper_margins"] = (
        f"{out['paper_phase_margin_deg']:.0f}° phase margin, crossover {out['paper_crossover_rad_s']:.1f} rad/s"
    )
    v.claim(
        out["rise_time_simulated_s"] < VALVE_RISE_LIMIT_S and out["overshoot_simulated"] < VALVE_OVERSHOOT_LIMIT,
        "validation.md §11",
        "the designed PI meets the paper's valve-loop requirements in vlm",
    )


# The Basilisk comparison's pulse train (validation.md §12) and the effector's steps.
BASILISK_ON_TIMES_S = [5e-3, 1e-2, 2e-2, 5e-2, 1e-1]
BASILISK_STEPS_S = [1e-3, 5e-3]
# Short pulses against a 5 ms step: the quantisation of on-times.
BASILISK_SHORT_S = [5e-4, 1e-3, 2.4e-3]


def datasheet(v: Values) -> None:
    """Section 12: the paper thruster's datasheet and its Basilisk export."""
    from vlm import basilisk

    # The full on-time grid (the export's off-ramp is calibrated on it), duty 1 only.
    sheet = vlm.characterize(duties=[1.0])
    s = sheet.summary

    def impulse_at(k: int, t_on: float) -> float:
        j = int(np.argmin(np.abs(sheet.on_time_s - t_on)))
        assert abs(sheet.on_time_s[j] / t_on - 1) < 1e-12
        return float(sheet.pulses["impulse_n_s"][k, j])

    rows = []
    for k, p in enumerate(sheet.tank_pressure_pa):
        rows.append(
            [
                f"{p / 1e5:.2f}",
                f"{s['steady_thrust_n'][k] * 1e3:.3f}",
                f"{s['steady_specific_impulse_s'][k]:.1f}",
                f"{s['steady_chamber_pressure_pa'][k] / 1e5:.2f}",
                f"{s['minimum_on_time_s'][k] * 1e3:.3f}",
                sci(s["minimum_impulse_bit_n_s"][k], 1),
                f"{s['opening_delay_s'][k] * 1e3:.3f}",
                f"{s['thrust_delay_s'][k] * 1e3:.1f}",
                f"{s['rise_time_s'][k] * 1e3:.1f}",
                f"{s['closing_delay_s'][k] * 1e3:.1f}",
                f"{s['fall_time_s'][k] * 1e3:.0f}",
                sci(impulse_at(k, 1e-3), 2),
                sci(impulse_at(k, 1e-2), 2),
                sci(impulse_at(k, 1e-1), 2),
            ]
        )
    v["datasheet_summary"] = table(
        [
            "p_tank (bar)",
            "F_ss (mN)",
            "Isp (s)",
            "p1 (bar)",
            "t_on,min (ms)",
            "MIB (N s)",
            "opening (ms)",
            "to 10 % (ms)",
            "rise (ms)",
            "closing (ms)",
            "fall (ms)",
            "I(1 ms) (N s)",
            "I(10 ms) (N s)",
            "I(100 ms) (N s)",
        ],
        rows,
    )
    doc = basilisk.export(sheet)
    p_t = float(sheet.tank_pressure_pa[0])
    n = len(BASILISK_ON_TIMES_S)
    # vlm's impulse bits at on-times between the tabulated ones (except 10 and 100 ms).
    pulses = vlm.characterize(tank_pressures_pa=[p_t], on_times_s=[*BASILISK_ON_TIMES_S, *BASILISK_SHORT_S], duties=[1.0])
    ref = pulses.pulses["impulse_n_s"][0, :n]
    by_step = {dt: basilisk.pulse_impulses(doc, BASILISK_ON_TIMES_S, dt, p_t) for dt in BASILISK_STEPS_S}
    rows = []
    for j, t_on in enumerate(BASILISK_ON_TIMES_S):
        row = [f"{t_on * 1e3:g}", sci(ref[j], 3)]
        for dt in BASILISK_STEPS_S:
            row.append(f"{(by_step[dt][j] / ref[j] - 1) * 100:+.2f} %")
        rows.append(row)
    v["basilisk_agreement"] = table(
        ["on-time (ms)", "vlm impulse (N s)", *[f"Basilisk, {dt * 1e3:g} ms step" for dt in BASILISK_STEPS_S]], rows
    )
    # The step's own tail-off as the off-ramp, for the comparison in the text.
    step_doc = {**doc, "pressures": [{**e, "off_ramp": e["step_off_ramp"]} for e in doc["pressures"]]}
    with_step = basilisk.pulse_impulses(step_doc, BASILISK_ON_TIMES_S, 1e-3, p_t) / ref - 1
    j5, j20 = BASILISK_ON_TIMES_S.index(5e-3), BASILISK_ON_TIMES_S.index(2e-2)
    v["basilisk_step_ramp"] = (
        f"{abs(with_step[j5]) * 100:.0f} % {'less' if with_step[j5] < 0 else 'more'} impulse than vlm at 5 ms and "
        f"{abs(with_step[j20]) * 100:.0f} % {'less' if with_step[j20] < 0 else 'more'} at 20 ms"
    )
    # The local exponent of I(t_on) at 5 ms, from the tabulated neighbours.
    t_grid = sheet.on_time_s
    i_grid = sheet.pulses["impulse_n_s"][0]
    j = int(np.searchsorted(t_grid, 5e-3))
    v["impulse_exponent_5ms"] = f"{math.log(i_grid[j] / i_grid[j - 1]) / math.log(t_grid[j] / t_grid[j - 1]):.1f}"
    short_ref = pulses.pulses["impulse_n_s"][0, n:]
    short = basilisk.pulse_impulses(doc, BASILISK_SHORT_S, 5e-3, p_t)
    fine = basilisk.pulse_impulses(doc, BASILISK_SHORT_S, 5e-5, p_t)
    rows = [
        [f"{t * 1e3:g}", sci(r, 2), sci(b, 2), sci(f, 2)] for t, r, b, f in zip(BASILISK_SHORT_S, short_ref, short, fine)
    ]
    v["basilisk_quantisation"] = table(
        ["on-time (ms)", "vlm impulse (N s)", "Basilisk, 5 ms step (N s)", "Basilisk, 0.05 ms step (N s)"], rows
    )


# Fast stepping against exact stepping (validation.md §13): the scenarios of the contract.
FAST_SCENARIOS = [
    ("paper", None, None),
    ("single_thruster_step", "single_thruster_step.json", None),
    ("open_loop_coast", "open_loop_coast.json", None),
    ("three_axis_slew", "three_axis_slew.json", None),
    ("paper_energy (200 s)", "paper_energy.json", 200.0),
]
# A sample's neighbourhood (0.5 s at 100 Hz), the window of the hold's means (±5 s), and
# the fraction of its peak below which a chamber is in the attitude hold (tests/fast.rs).
FAST_NEIGHBOURHOOD = 50
FAST_MEAN_WINDOW = 500
FAST_HOLD = 1e-2


def fast_stepping(v: Values) -> None:
    """Section 13: fast stepping (model.md §10c) against exact stepping, the contract's
    measures (the same as crates/vlm-core/tests/fast.rs, which asserts them)."""
    rows = []
    for name, file, duration in FAST_SCENARIOS:
        sc = vlm.Scenario.paper() if file is None else vlm.Scenario.from_file(ROOT / "scenarios" / file)
        if duration is not None:
            sc = sc.with_overrides({"duration_s": duration})
        exact = vlm.simulate(sc, log_rate_hz=100.0)
        fast = vlm.simulate(sc.with_overrides({"integrator.stepping": "fast"}), log_rate_hz=100.0)
        tight = vlm.simulate(sc.with_overrides({"integrator.rtol": sc.get("integrator.rtol") / 10.0}), log_rate_hz=100.0)
        e, f = exact.summary, fast.summary
        rel = lambda k: abs(f[k] / e[k] - 1.0)  # noqa: E731
        q = lambda r: np.stack([r.signals[f"attitude.quaternion.{c}"] for c in "wxyz"])  # noqa: E731
        dot = np.abs(np.sum(q(exact) * q(fast), axis=0)).clip(max=1.0)
        attitude = float(np.max(2.0 * np.degrees(np.arccos(dot))))
        pressure, hold_fast, hold_tight, chip = 0.0, 0.0, 0.0, 0.0
        for c in range(len(sc.get("thrusters"))):
            pe, pf, pt = (r.signals[f"thruster{c}.chamber_pressure_pa"] for r in (exact, fast, tight))
            peak = float(pe.max())
            scale = np.maximum(np.abs(pe), max(1e-3 * peak, 1e-300))
            repro = np.abs(pt - pe) <= 1e-3 * scale
            n = len(pe)
            for i in range(n):
                lo, hi = max(0, i - FAST_NEIGHBOURHOOD), min(n, i + FAST_NEIGHBOURHOOD + 1)
                if pe[i] >= FAST_HOLD * peak and repro[lo:hi].all():
                    pressure = max(pressure, abs(pf[i] - pe[i]) / scale[i])
                else:
                    lo, hi = max(0, i - FAST_MEAN_WINDOW), min(n, i + FAST_MEAN_WINDOW + 1)
                    me, mf, mt = pe[lo:hi].mean(), pf[lo:hi].mean(), pt[lo:hi].mean()
                    s_me = max(abs(me), 1e-3 * peak, 1e-300)
                    hold_fast, hold_tight = max(hold_fast, abs(mf - me) / s_me), max(hold_tight, abs(mt - me) / s_me)
            te, tf = exact.signals[f"thruster{c}.chip_temperature_k"], fast.signals[f"thruster{c}.chip_temperature_k"]
            chip = max(chip, float(np.max(np.abs(tf - te))))
        fs = f["fast"]
        taken = fs["replayed_channel_periods"] / (fs["replayed_channel_periods"] + fs["exact_channel_periods"])
        v.claim(
            rel("total_impulse_n_s") <= 1e-4 and rel("propellant_used_kg") <= 1e-4 and attitude <= 0.01
            and pressure <= 0.01 and hold_fast <= hold_tight + 0.01 and chip <= 0.01,
            "validation.md §13",
            f"fast stepping meets the accuracy contract on {name}",
        )
        hold = "-" if hold_fast == 0.0 and hold_tight == 0.0 else f"{100 * hold_fast:.2f} % ({100 * hold_tight:.2f} %)"
        rows.append(
            [
                name,
                f"{100 * taken:.0f} %",
                f"{e['steps']} / {f['steps']}",
                sci(max(rel("total_impulse_n_s"), 1e-16), 1),
                sci(max(rel("propellant_used_kg"), 1e-16), 1),
                sci(max(attitude, 1e-16), 1),
                f"{100 * pressure:.3f} %",
                hold,
                sci(chip, 1) if chip > 0.0 else "0",
                sci(fs["max_impulse_error"], 1),
            ]
        )
    v["fast_contract"] = table(
        [
            "scenario",
            "periods from the fit",
            "steps, exact / fast",
            "total impulse",
            "propellant",
            "attitude (deg)",
            "chamber pressure",
            "hold: 10 s means (exact at rtol/10)",
            "chip (K)",
            "largest check",
        ],
        rows,
    )


def basilisk_cosim(v: Values) -> None:
    """Section 14: vlm's thrusters inside Basilisk beside Basilisk's ideal thrusters, the
    paper's slew under Basilisk's flight software (examples/basilisk_cosim.py)."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import basilisk_cosim as cosim
    finally:
        sys.path.pop(0)
    r = cosim.compare(duration_s=80.0, fsw_step_s=0.1)
    names = {
        "vlm": "vlm's thrusters (valve, chamber, tank)",
        "ideal": "Basilisk's ideal thrusters",
        "ideal_fine": "Basilisk's ideal thrusters",
    }
    rows = []
    for k, (_, step) in cosim.FLIGHTS.items():
        step_ms = 5.0 if step is None else 1e3 * step
        settle = r["settle_s"][k]
        rows.append(
            [
                names[k],
                f"{step_ms:g}",
                f"{r['final_error_deg'][k]:.2f}",
                "not within 80 s" if math.isnan(settle) else f"{settle:.1f}",
                f"{r['propellant_kg'][k] * 1e6:.3f}",
                f"{r['impulse_n_s'][k] * 1e3:.3f}",
                f"{r['isp_s'][k]:.1f}",
                "-" if k == "vlm" else f"{r['max_error_difference_deg'][k]:.2f}",
            ]
        )
    v["basilisk_cosim"] = table(
        [
            "thrusters",
            "step (ms)",
            "error at 80 s (deg)",
            "within 1 deg from (s)",
            "propellant (mg)",
            "impulse (mN s)",
            "specific impulse (s)",
            "largest difference to vlm (deg)",
        ],
        rows,
    )
    steps = [5e-3, 1e-3, 2.5e-4]
    on_times = [3e-3, 5e-3, 10e-3, 50e-3]
    v["basilisk_ideal_pulses"] = table(
        ["on-time (ms)", *[f"step {1e3 * h:g} ms" for h in steps]],
        [[f"{1e3 * on:g}", *[f"{100 * cosim.ideal_pulse_fraction(on, h):.1f} %" for h in steps]] for on in on_times],
    )
    v["basilisk_cosim_thrust"] = f"{r['full_thrust_n'] * 1e3:.2f} mN"
    lost_steps = [(1.0 - cosim.ideal_pulse_fraction(5e-3, h)) * 5e-3 / h for h in steps]
    v.claim(all(0.6 <= x <= 0.8 for x in lost_steps), "validation.md §14", f"the ideal thruster loses about 0.7 of a step per pulse ({lost_steps})")
    # The exactness of the coupling, as tests/python/test_basilisk_cosim.py measures it.
    sys.path.insert(0, str(ROOT / "tests" / "python"))
    try:
        import test_basilisk_cosim as coupling
    finally:
        sys.path.pop(0)
    alone = coupling.vlm_alone()
    worst = [0.0, 0.0]
    for task_step_s in (5e-3, 20e-3):
        t, p, h, _ = coupling.cosim(task_step_s)
        for j, (got, name) in enumerate(((p, "total_impulse_vector_n_s"), (h, "total_angular_impulse_n_m_s"))):
            want = coupling.at(alone, name, t)
            worst[j] = max(worst[j], float(np.max(np.abs(got - want)) / np.max(np.abs(want[-1]))))
    v["basilisk_momentum"] = f"{sci(worst[0], 1)} and {sci(worst[1], 1)}"
    v["basilisk_cosim_impulse_less"] = percent(1.0 - r["impulse_n_s"]["vlm"] / r["impulse_n_s"]["ideal_fine"], 0)
    for holds, statement in [
        (r["propellant_kg"]["vlm"] < r["propellant_kg"]["ideal_fine"], "vlm's thrusters use less propellant than the converged ideal ones"),
        (r["settle_s"]["vlm"] > r["settle_s"]["ideal_fine"], "the slew on vlm's thrusters settles later than on the converged ideal ones"),
        (math.isnan(r["settle_s"]["ideal"]) and not math.isnan(r["settle_s"]["ideal_fine"]), "the ideal thrusters settle at 0.25 ms, not at 5 ms"),
        (cosim.ideal_pulse_fraction(5e-3, 5e-3) < 0.5, "at a 5 ms step a 5 ms pulse of the ideal thruster delivers a fraction of its impulse"),
    ]:
        v.claim(holds, "validation.md §14", statement)


def calibration(v: Values) -> None:
    """Section 15: vlm.calibrate on synthetic data (coverage) and on the measured chips."""
    from vlm.calibration import OperatingPoints

    # Synthetic recovery, as tests/python/test_calibrate.py checks it.
    sys.path.insert(0, str(ROOT / "tests" / "python"))
    try:
        import test_calibrate as tc
    finally:
        sys.path.pop(0)
    peak = float(np.max(vlm.simulate(tc.stand().with_overrides(tc.TRUTH)).signals["thruster0.thrust_n"]))
    inside, ratios, checks = 0, [], 0
    for seed in range(20):
        fit = vlm.calibrate(tc.stand(), tc.synthetic(seed, 0.02 * peak), tc.PARAMETERS)
        for path, truth in tc.TRUTH.items():
            z = abs(fit.values[path] - truth) / fit.standard_errors[path]
            inside += z <= 2.0
            ratios.append(z)
            checks += 1
    v["calibration_coverage"] = f"{inside} of {checks}"
    v["calibration_mean_z"] = f"{float(np.mean(ratios)):.2f}"

    # The measured chips: one discharge coefficient, one loss conductance.
    rel = 0.05
    v["calibration_sigma"] = percent(rel, 0)
    sc = vlm.measured.chip_nozzle(1e-9).with_overrides({"thruster.thermal.model": "energy_balance"})
    points = OperatingPoints(quantities=["mass_flow_kg_s", "heater_power_w"], relative_sigma={"mass_flow_kg_s": rel, "heater_power_w": rel})
    fit = vlm.calibrate(
        sc,
        points,
        {"thruster.discharge_coefficient": (0.05, 1.0), "thruster.thermal.loss_conductance_w_k": {"bounds": (1e-4, 1.0), "start": 0.01}},
    )
    cd, g = fit.values["thruster.discharge_coefficient"], fit.values["thruster.thermal.loss_conductance_w_k"]
    se_cd, se_g = fit.standard_errors["thruster.discharge_coefficient"], fit.standard_errors["thruster.thermal.loss_conductance_w_k"]
    r = fit.residuals["operating points"]  # per chip: flow, then heater power
    t_amb = float(sc.get("thruster.heater.ambient_temperature_k"))
    rows = []
    for k, row in enumerate(points.rows):
        t_chip = row["temperature_k"]
        if t_chip is None:
            t_chip = vlm.nozzle(vlm.measured.chip_nozzle(row["throat_area_m2"]), row["inlet_pressure_pa"])["chamber_temperature_k"]
        own_cd = 1.0 / row["mass_flow_ratio"]
        rows.append(
            [
                row["name"].replace("_", " "),
                f"{own_cd:.3f}",
                f"{r[2 * k]:+.1f}",
                f"{g * (t_chip - t_amb):.2f}",
                f"{row['loss_w']:.2f}",
                f"{r[2 * k + 1]:+.1f}",
            ]
        )
    v["calibration_chips"] = table(
        [
            "chip",
            "its own discharge coefficient",
            "flow residual with the common one (sigma)",
            "fitted loss G (T - T_amb) (W)",
            "measured environmental loss (W)",
            "heater power residual (sigma)",
        ],
        rows,
    )
    v["calibration_cd"] = f"{cd:.3f} ± {se_cd:.3f}"
    v["calibration_g"] = f"{g:.4f} ± {se_g:.4f} W/K"
    k_tau = float(sc.get("thruster.heater.gain_k_w_s")) * float(sc.get("thruster.heater.time_constant_s"))
    v["calibration_g_over_23"] = f"{g * k_tau:.0f}"
    v.claim(max(abs(r[0]), abs(r[2])) > 3.0, "validation.md §15", "one discharge coefficient misses a chip's flow by more than 3 sigma")
    v.claim(max(abs(r[1]), abs(r[3])) < 2.0, "validation.md §15", "one loss conductance fits both chips' heater powers within 2 sigma")
    v.claim(all(abs(float(x[3]) / float(x[4]) - 1.0) < 0.1 for x in rows), "validation.md §15", "the fitted loss is within 10 % of the measured one")


def compute(runs: Runs) -> Values:
    v = Values()
    fig3(v)
    steady = fig7(v, runs)
    fig8(v, runs)
    valve_loops(v, runs, steady)
    coupled_reference(v, runs)
    measured_data(v)
    energy_balance(v)
    linearisation(v)
    datasheet(v)
    fast_stepping(v)
    basilisk_cosim(v)
    calibration(v)
    return v


# ---- the documents -------------------------------------------------------------------


class MarkerError(Exception):
    pass


def render(path: Path, text: str, values: dict[str, str], used: set[str]) -> str:
    def replace(m: re.Match[str]) -> str:
        name, body = m.group("name"), m.group("body")
        if name not in values:
            raise MarkerError(f"{path.name}: '{name}' is not a value this script generates")
        used.add(name)
        value = values[name]
        if body.startswith("\n"):
            return f"<!-- generated: {name} -->\n\n{value}\n\n<!-- end generated -->"
        if "\n" in value:
            raise MarkerError(f"{path.name}: '{name}' is a block: put its markers on lines of their own")
        if not text[text.rfind("\n", 0, m.start()) + 1 : m.start()].strip():
            # A line that starts with "<!--" opens an HTML block and would end the paragraph.
            raise MarkerError(f"{path.name}: the value '{name}' starts a line: reflow the sentence")
        return f"<!-- generated: {name} -->{value}<!-- end generated -->"

    return MARKER.sub(replace, text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="exit 1 with a diff if a document differs")
    mode.add_argument("--write", action="store_true", help="rewrite the generated regions")
    mode.add_argument("--list", action="store_true", help="print every generated value")
    args = parser.parse_args()

    t0 = time.perf_counter()
    runs = simulate_all()
    values = compute(runs)
    if args.list:
        for name, text in values.text.items():
            print(f"--- {name}\n{text}")
        return 0

    used: set[str] = set()
    stale = []
    try:
        for path in DOCS:
            old = path.read_text(encoding="utf-8")
            new = render(path, old, values.text, used)
            if new == old:
                continue
            rel = str(path.relative_to(ROOT))
            if args.write:
                path.write_text(new, encoding="utf-8")
                print(f"wrote {rel}")
            else:
                stale.append(rel)
                sys.stdout.writelines(
                    difflib.unified_diff(
                        old.splitlines(keepends=True), new.splitlines(keepends=True), f"a/{rel}", f"b/{rel}"
                    )
                )
    except MarkerError as marker_error:
        print(f"docs/tables.py: {marker_error}", file=sys.stderr)
        return 1
    errors = [f"'{name}' is generated but no document uses it" for name in values.text if name not in used]
    errors += values.failed_claims
    runs_note = ", ".join(f"{k} {s:.1f} s" for k, s in runs.seconds.items())
    print(f"docs/tables.py: {time.perf_counter() - t0:.1f} s ({runs_note})", file=sys.stderr)
    for error in errors:
        print(f"docs/tables.py: {error}", file=sys.stderr)
    if stale:
        print(
            f"docs/tables.py: generated numbers differ in {', '.join(stale)}; "
            "regenerate with `.venv/bin/python docs/tables.py --write` (or `make doc-tables`)",
            file=sys.stderr,
        )
    return 1 if stale or errors else 0


if __name__ == "__main__":
    sys.exit(main())
