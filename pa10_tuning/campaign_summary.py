"""The summary of a campaign's table: the success rate with its Clopper–Pearson interval, error quantiles, the
failure reasons and the worst runs (:mod:`pa10_tuning.campaign` writes it as ``summary.json``).

A run's success is the simulator's (:mod:`pa10_tuning.simulation.summary`): it completed its duration with no
flag (saturation, a speed beyond its limit or at the reply's encoding limit, a limit cycle).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

#: Worst runs listed in the summary.
WORST_RUNS = 5


def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper–Pearson) two-sided interval of a binomial proportion."""
    from scipy.stats import beta

    alpha = 1.0 - confidence
    low = 0.0 if successes == 0 else float(beta.ppf(alpha / 2, successes, trials - successes + 1))
    high = 1.0 if successes == trials else float(beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return low, high


def _quantiles(values: np.ndarray) -> dict[str, float | None]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"p05": None, "p50": None, "p95": None, "max": None, "count": 0}
    p05, p50, p95 = np.quantile(finite, [0.05, 0.5, 0.95])
    return {
        "p05": float(p05), "p50": float(p50), "p95": float(p95), "max": float(finite.max()), "count": int(finite.size)
    }  # fmt: skip


def _float_column(table: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in table[name]], dtype=float)


def worst_runs(table: Mapping[str, np.ndarray], count: int = WORST_RUNS) -> list[int]:
    """Row indices of the worst runs: failures first (earliest end first), then the largest RMS(p̃)."""
    success = table["success"].astype(bool)
    rms = _float_column(table, "rms_position_error_mm")
    simulated = _float_column(table, "simulated_s")
    order = sorted(
        range(success.size),
        key=lambda i: (bool(success[i]), simulated[i] if not success[i] else 0.0, -np.nan_to_num(rms[i], nan=np.inf)),
    )
    return order[:count]


def summarise_campaign(table: Mapping[str, np.ndarray], manifest: Mapping[str, Any]) -> dict[str, Any]:
    """Success rate with its Clopper–Pearson 95 % interval, error quantiles, failure reasons, worst runs."""
    n = int(table["run"].size)
    success = table["success"].astype(bool)
    k = int(success.sum())
    low, high = clopper_pearson(k, n)
    reasons: dict[str, int] = {}
    for ended, flags, ok in zip(table["ended"], table["flags"], success, strict=True):
        if ok:
            continue
        for reason in failure_reasons(str(ended), str(flags or "")):
            reasons[reason] = reasons.get(reason, 0) + 1
    worst = []
    for i in worst_runs(table):
        worst.append(
            {
                "row": i,
                "run": int(table["run"][i]),
                "success": bool(success[i]),
                "ended": str(table["ended"][i]),
                "flags": str(table["flags"][i]),
                "rms_position_error_mm": _none(table["rms_position_error_mm"][i]),
                "peak_position_error_mm": _none(table["peak_position_error_mm"][i]),
                "payload_mass_kg": float(table["payload_mass_kg"][i]),
                "mass_scale": [float(table[f"mass_scale_{j}"][i]) for j in _joint_numbers(table, "mass_scale_")],
                "rerun": f"pa10-tune simulate --campaign DIR --campaign-row {i}",
            }
        )
    spec = manifest["spec"]
    return {
        "schema": "pa10_tuning.campaign_summary",
        "campaign_id": manifest["campaign_id"],
        "runs": n,
        "case": spec["case"],
        "duration_s": spec["duration_s"],
        "seed": spec["seed"],
        "gains": manifest["gains"]["name"],
        "task": manifest["task"]["name"],
        "uncertainty": manifest["uncertainty"]["name"],
        "successes": k,
        "success_rate": k / n,
        "success_rate_ci95": [low, high],
        "success_definition": (
            "completed the duration with no torque saturation in more than 1 % of frames, no joint speed beyond "
            "its limit or at the reply's encoding limit, and no limit cycle (pa10_tuning.simulation.summary)"
        ),
        "failure_reasons": reasons,
        "quantiles": {
            name: _quantiles(_float_column(table, name))
            for name in (
                "rms_position_error_mm",
                "rms_orientation_error_rad",
                "peak_position_error_mm",
                "peak_orientation_error_rad",
                "peak_torque_share_of_limit",
                "torque_saturation_share",
            )
        },
        "worst_runs": worst,
        "wall_time_s_total": float(np.nansum(_float_column(table, "wall_time_s"))),
    }


def failure_reasons(ended: str, flags: str) -> list[str]:
    """Why a run failed, without its instants and amounts, so that runs failing alike count together."""
    import re

    if ended != "completed":
        reason = re.sub(r" at t = [-0-9.e+]+ s", "", ended)
        return [re.sub(r"\(status 0x[0-9A-F]+, ", "(", reason)]
    return [re.split(r" in [0-9.]+ %| on joint|: velocity", flag)[0].strip() for flag in flags.split("; ") if flag]


def _none(value: Any) -> float | None:
    return None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)


def _joint_numbers(table: Mapping[str, np.ndarray], prefix: str) -> Iterator[int]:
    j = 1
    while f"{prefix}{j}" in table:
        yield j
        j += 1


def format_campaign(summary: Mapping[str, Any]) -> str:
    """Plain-text campaign summary."""
    low, high = summary["success_rate_ci95"]
    q = summary["quantiles"]["rms_position_error_mm"]
    peak = summary["quantiles"]["peak_position_error_mm"]
    lines = [
        f"Campaign {summary['campaign_id']}: {summary['runs']} runs of {summary['gains']} (case {summary['case']})"
        f" on {summary['task']} with uncertainty {summary['uncertainty']}, seed {summary['seed']}",
        f"  success: {summary['successes']}/{summary['runs']} = {100 * summary['success_rate']:.1f} %"
        f" (Clopper-Pearson 95 %: {100 * low:.1f}-{100 * high:.1f} %)",
    ]
    if q["count"]:
        lines.append(
            f"  RMS(p̃) [mm]: median {q['p50']:.3g}, 95 % {q['p95']:.3g}, max {q['max']:.3g};"
            f" peak |p̃| [mm]: median {peak['p50']:.3g}, 95 % {peak['p95']:.3g}, max {peak['max']:.3g}"
        )
    for reason, count in summary["failure_reasons"].items():
        lines.append(f"  failed: {count} x {reason}")
    for worst in summary["worst_runs"][:3]:
        lines.append(
            f"  worst row {worst['row']}: {worst['ended']}{'; ' + worst['flags'] if worst['flags'] else ''};"
            f" RMS(p̃) {worst['rms_position_error_mm']} mm; payload {worst['payload_mass_kg']:.2f} kg"
            f" (re-run: {worst['rerun']})"
        )
    return "\n".join(lines)
