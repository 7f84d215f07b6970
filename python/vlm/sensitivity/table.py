"""The report of the sensitivity analysis: Table II beside the paper's, the worst cases, as
Markdown and as JSON."""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

from vlm.sensitivity.runs import HOLDING_TOLERANCE, Analysis, Study
from vlm.sensitivity.sampling import Parameter

__all__ = ["PAPER_TABLE_II", "PAPER_WORST_CASE", "to_json", "to_markdown"]

# Table II of the paper: rank correlations, in the paper's row order.
PAPER_TABLE_II: dict[str, dict[str, dict[str, float]]] = {
    "thruster": {
        "thrust": {
            "beta1": 0.625, "beta2": 0.115, "alpha1": 0.108, "alpha2": -0.106, "tau": 0.085,
            "K": 0.075, "b": -0.066, "A": -0.066, "a_p": 0.018, "a_T": 0.006,
        },
        "specific_impulse": {
            "beta1": 0.747, "beta2": 0.088, "alpha1": 0.048, "alpha2": 0.011, "tau": 0.091,
            "K": 0.092, "b": -0.010, "A": 0.045, "a_p": 0.042, "a_T": 0.027,
        },
    },
    "valve": {
        "valve_mass_flow": {
            "N": 0.055, "R_c": -0.052, "c": -0.051, "d_g0": -0.049, "k": -0.046, "L_p": -0.044,
            "g": -0.039, "d_s": -0.038, "M": -0.023, "d_i": -0.011, "a": -0.008,
        },
    },
}
# Section III: the largest deviation from the reference, as a fraction.
PAPER_WORST_CASE: dict[str, float] = {"thrust": 0.001, "specific_impulse": 0.028, "valve_mass_flow": 0.0002}


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:+.{digits}f}"


def _percent(x: float | None) -> str:
    if x is None or math.isnan(x):
        return "—"
    return f"{100.0 * x:.3g} %"


def _rows(study: Study) -> list[Parameter]:
    """The study's parameters in the paper's Table II order (then any others)."""
    paper = PAPER_TABLE_II.get(study.name, {})
    order = list(next(iter(paper.values()), {}).keys())
    ranked = sorted(study.parameters, key=lambda p: order.index(p.symbol) if p.symbol in order else len(order))
    return ranked


def to_markdown(analysis: Analysis) -> str:
    """Table II (ours beside the paper's) and the worst cases, as Markdown."""
    out: list[str] = []
    th, va = analysis.thruster, analysis.valve
    sc = analysis.scenario
    f_mn = 1e3 * float(sc.get("commands[0].thrust_n[0]"))
    out.append("## Table II: rank correlation between each parameter and the change in the output")
    out.append("")
    out.append(
        f"Spearman rank correlation over every min/max combination of Table I; scenario "
        f"`{sc.name}`: thruster 0 holds {f_mn:g} mN in closed loop for {sc.duration_s:g} s "
        f"(the others off), heater at constant power, exhaust temperature "
        f"`{sc.get('thruster.exhaust_temperature')}`. Thrust and Isp: means from "
        f"{analysis.window_start_s:g} s to the end; valve mass flow: mean over the whole run "
        f"(see `vlm.sensitivity`)."
    )
    out.append("")
    out.append(f"### Thruster model ({len(th.design)} runs + reference, {th.failed} failed)")
    out.append("")
    out.append("| par. | thrust (ours) | thrust (paper) | Isp (ours) | Isp (paper) |")
    out.append("|---|---:|---:|---:|---:|")
    paper_th = PAPER_TABLE_II["thruster"]
    for p in _rows(th):
        out.append(
            f"| {p.symbol} | {_fmt(th.correlation['thrust'][p.symbol])} | {_fmt(paper_th['thrust'].get(p.symbol))} "
            f"| {_fmt(th.correlation['specific_impulse'][p.symbol])} "
            f"| {_fmt(paper_th['specific_impulse'].get(p.symbol))} |"
        )
    out.append("")
    out.append(f"### Valve model ({len(va.design)} runs + reference, {va.failed} failed)")
    out.append("")
    has_thrust = "thrust" in va.correlation
    out.append("| par. | mass flow (ours) | mass flow (paper) |" + (" thrust, last second (ours) |" if has_thrust else ""))
    out.append("|---|---:|---:|" + ("---:|" if has_thrust else ""))
    paper_va = PAPER_TABLE_II["valve"]["valve_mass_flow"]
    for p in _rows(va):
        extra = f" {_fmt(va.correlation['thrust'][p.symbol])} |" if has_thrust else ""
        out.append(
            f"| {p.symbol} | {_fmt(va.correlation['valve_mass_flow'][p.symbol])} | {_fmt(paper_va.get(p.symbol))} |"
            + extra
        )
    out.append("")
    out.append("### Worst-case deviation from the reference")
    out.append("")
    out.append(
        "| study | output | reference | worst case (ours) | worst case (paper) "
        "| worst case, runs that hold the thrust (ours) | worst run |"
    )
    out.append("|---|---|---:|---:|---:|---:|---|")
    units = {"thrust": ("mN", 1e3), "specific_impulse": ("s", 1.0), "valve_mass_flow": ("mg/s", 1e6)}
    for study in (th, va):
        for o in study.outputs:
            unit, scale = units.get(o.key, ("", 1.0))
            w = study.worst_case.get(o.key)
            wh = study.worst_case_holding.get(o.key)
            at = ", ".join(f"{k}={v:.4g}" for k, v in w.setting.items()) if w else "—"
            paper = PAPER_WORST_CASE.get(o.key) if study.name == "thruster" or o.key != "thrust" else None
            out.append(
                f"| {study.name} | {o.label} | {scale * study.reference[o.key]:.6g} {unit} "
                f"| {_percent(w.deviation if w else None)} | {_percent(paper)} "
                f"| {_percent(wh.deviation if wh else None)} | {at} |"
            )
    out.append("")
    for study in (th, va):
        if study.holding is not None:
            out.append(
                f"- {study.name} study: {study.not_holding} of {len(study.design)} runs do not hold the "
                f"thrust command to {100 * HOLDING_TOLERANCE:g} % over the last second."
            )
    out.append(
        f"- {len(th.design) + len(va.design) + 2} runs in {analysis.wall_time_s:.1f} s wall "
        f"(thruster {th.wall_time_s:.1f} s, valve {va.wall_time_s:.1f} s)."
    )
    return "\n".join(out) + "\n"


def _study_json(study: Study) -> dict[str, Any]:
    return {
        "parameters": [dataclasses.asdict(p) for p in study.parameters],
        "outputs": [dataclasses.asdict(o) for o in study.outputs],
        "runs": len(study.design),
        "design": "full_factorial(parameters): run i sets parameter j to its maximum where bit k-1-j of i is set",
        "failed": study.failed,
        "errors": [e for e in study.errors if e],
        "not_holding_thrust": study.not_holding if study.holding is not None else None,
        "reference": study.reference,
        "rank_correlation": study.correlation,
        "paper_rank_correlation": PAPER_TABLE_II.get(study.name, {}),
        "worst_case": {k: dataclasses.asdict(w) for k, w in study.worst_case.items()},
        "worst_case_holding_thrust": {k: dataclasses.asdict(w) for k, w in study.worst_case_holding.items()},
        "paper_worst_case": {o.key: PAPER_WORST_CASE.get(o.key) for o in study.outputs},
        "relative_change": {k: [float(f"{x:.6g}") for x in v] for k, v in study.relative_change.items()},
        "wall_time_s": study.wall_time_s,
    }


def _no_nan(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_no_nan(v) for v in x]
    return x


def to_json(analysis: Analysis) -> dict[str, Any]:
    """The analysis as JSON-ready data (NaN as ``null``)."""
    data: dict[str, Any] = _no_nan(
        {
            "method": "full factorial of Table I min/max; Spearman rank correlation with the relative change",
            "window_start_s": analysis.window_start_s,
            "scenario": json.loads(analysis.scenario.to_json()),
            "thruster": _study_json(analysis.thruster),
            "valve": _study_json(analysis.valve),
            "wall_time_s": analysis.wall_time_s,
        }
    )
    return data
