"""Run summaries: the chapter's Table 3 errors, peaks, effort, and what makes a run a failure.

A run is a **success** only when it completed its duration *and* none of these holds (each becomes a flag):

* the torque sat at a drive's limit in more than :data:`SATURATION_SHARE_LIMIT` of the logged frames;
* a joint speed beyond its limit, or at the largest value the reply's speed field encodes (|q̇| >= 6.5534
  rad/s: +32767 or -32768 counts), in any frame;
* a limit cycle: in the second half of the run, a joint's velocity error oscillates periodically — its
  dominant frequency at least :data:`LIMIT_CYCLE_FREQUENCY_SHARE` of the Nyquist frequency of the frame period
  (a period of at most 10 frames), at least :data:`LIMIT_CYCLE_PEAK_POWER_SHARE` of the oscillation's power
  within ±2 bins of that frequency (a line, not broadband noise), and an amplitude (RMS about the mean) of at
  least :data:`LIMIT_CYCLE_MIN_RMS_RAD_S`: the chattering of a sampled loop at its stability edge (at Nyquist,
  or at Nyquist/2 when the torque switches every second frame), which RMS errors alone hide.

``ended`` says how the run ended ("completed": it reached the end of its duration); ``outcome`` says what it
was worth: ``"success"`` or ``"failed"``, with ``failed_because`` listing the flags. A run that completed its
duration with a flag is a **failed** run: in particular a speed beyond the joint limit, or at the encoding
limit (where the measured speed is clipped, so the controller acts on a wrong value), invalidates it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..certificate import Certificate
from ..robot import Robot
from ..task import Task

#: Largest share of logged frames with a torque at the drives' limit that still counts as a healthy run.
SATURATION_SHARE_LIMIT = 0.01
#: A torque within this fraction of the limit counts as "at the limit".
SATURATION_TOLERANCE = 0.995
#: Largest |q̇| the reply's int16 speed field encodes [rad/s] (32767 counts / 5000).
ENCODING_LIMIT_RAD_S = 32767 / 5000
#: Dominant frequency at or above this share of Nyquist (a period of at most 10 frames) may be a limit cycle.
LIMIT_CYCLE_FREQUENCY_SHARE = 0.2
#: Smallest share of the oscillation's power within ±2 frequency bins of the dominant one (a spectral line).
LIMIT_CYCLE_PEAK_POWER_SHARE = 0.5
#: Smallest RMS of the velocity-error oscillation that counts as a limit cycle [rad/s].
LIMIT_CYCLE_MIN_RMS_RAD_S = 0.01
#: The transient excluded from the peak errors that a linear prediction is compared with [s].
PEAK_SETTLING_S = 0.5

CHAPTER_TABLE_3 = {"A": [4.379, 0.021], "B": [1.816, 0.015], "C": [6.065, 0.014], "note": (
    "RMS(p̃), RMS(φ̃) as printed (units not given; Table 1's trajectory was lost, so only orders of "
    "magnitude compare)")}  # fmt: skip


def _rms(values: np.ndarray, times: np.ndarray, window_s: float) -> float:
    inside = times <= window_s + 1e-12
    if not np.any(inside):
        return math.nan
    return float(np.sqrt(np.mean(np.sum(values[inside] ** 2, axis=1))))


def _peak(values: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(values, axis=1))) if values.size else math.nan


def limit_cycle(times: np.ndarray, velocity_error: np.ndarray, frame_period_s: float | None) -> dict[str, Any] | None:
    """The limit-cycle check over the second half of a run (see the module docstring); None without data.

    Args:
        times: Log times [s], (k,).
        velocity_error: ṽ = v_d - q̇ [rad/s], (k, n).
        frame_period_s: The frame period [s]; None skips the check.

    Returns:
        ``{"detected", "joints", "dominant_frequency_Hz", "nyquist_Hz", "peak_power_share",
        "oscillation_rms_rad_s"}``: per joint the dominant frequency [Hz], the share of the oscillation's power
        within ±2 bins of it, and the RMS of the velocity error about its mean [rad/s].
    """
    if frame_period_s is None or times.size < 64:
        return None
    tail = velocity_error[times >= times[-1] / 2]
    if tail.shape[0] < 32:
        return None
    step = float(np.median(np.diff(times)))
    nyquist = 0.5 / step
    centred = tail - tail.mean(axis=0)
    spectrum = np.abs(np.fft.rfft(centred, axis=0)) ** 2
    frequencies = np.fft.rfftfreq(tail.shape[0], step)
    peak = np.argmax(spectrum[1:], axis=0) + 1
    dominant = frequencies[peak]
    total = np.maximum(spectrum[1:].sum(axis=0), np.finfo(float).tiny)
    line = np.array([spectrum[max(k - 2, 1) : k + 3, j].sum() for j, k in enumerate(peak)]) / total
    amplitude = np.sqrt(np.mean(centred**2, axis=0))
    hit = (
        (dominant >= LIMIT_CYCLE_FREQUENCY_SHARE * nyquist)
        & (line >= LIMIT_CYCLE_PEAK_POWER_SHARE)
        & (amplitude >= LIMIT_CYCLE_MIN_RMS_RAD_S)
    )
    return {
        "detected": bool(np.any(hit)),
        "joints": [int(j) + 1 for j in np.flatnonzero(hit)],
        "dominant_frequency_Hz": dominant.tolist(),
        "nyquist_Hz": nyquist,
        "peak_power_share": line.tolist(),
        "oscillation_rms_rad_s": amplitude.tolist(),
    }


def summarise(
    log: Mapping[str, np.ndarray],
    robot: Robot,
    task: Task,
    case: str,
    ended: str,
    certificate: Certificate | None,
    extra: Mapping[str, Any] | None = None,
    *,
    effort_limit_Nm: np.ndarray | None = None,
    frame_period_s: float | None = None,
) -> dict[str, Any]:
    """The run summary: RMS(p̃), RMS(φ̃) (chapter Table 3) over the simulated part of the task, peaks, effort,
    the failure flags and, with a certificate, the bound checks.

    Args:
        effort_limit_Nm: The torque at which the drives saturate, (n,); default the robot's effort limits.
        frame_period_s: The controller's frame period [s], for the limit-cycle check (None: not checked).
    """
    coordinates = robot.task_coordinates
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    t, x_error, z_norm, tau, qdot = log["t"], log["x_error"], log["z_norm"], log["tau"], log["qdot"]
    simulated = float(t[-1]) if t.size else 0.0
    window = min(task.duration_s, simulated)
    rms_p = _rms(x_error[:, position], t, window) if position else math.nan
    rms_phi = _rms(x_error[:, angles], t, window) if angles else math.nan
    settled = t >= PEAK_SETTLING_S
    limits = np.asarray(robot.effort_limit_Nm if effort_limit_Nm is None else effort_limit_Nm, float)
    at_limit = np.abs(tau) >= SATURATION_TOLERANCE * limits if tau.size else np.zeros((0, robot.n_joints), bool)
    saturation = float(np.mean(np.any(at_limit, axis=1))) if tau.size else 0.0
    speed = np.abs(qdot)
    beyond_speed = float(np.mean(np.any(speed > robot.velocity_limit_rad_s, axis=1))) if qdot.size else 0.0
    encoding = float(np.mean(np.any(speed >= ENCODING_LIMIT_RAD_S - 1e-9, axis=1))) if qdot.size else 0.0
    cycle = limit_cycle(t, log["v_error"], frame_period_s)
    flags = []
    if saturation > SATURATION_SHARE_LIMIT:
        flags.append(f"torque at a drive's limit in {100 * saturation:.1f} % of frames")
    if beyond_speed > 0:
        flags.append(f"a joint speed beyond its limit in {100 * beyond_speed:.1f} % of frames")
    if encoding > 0:
        flags.append(f"a joint speed at the reply's encoding limit (int16 counts / 5000: −6.5536 or "
                     f"+{ENCODING_LIMIT_RAD_S:.4f} rad/s, the measured speed clipped) in {100 * encoding:.1f} % "
                     "of frames")  # fmt: skip
    if cycle is not None and cycle["detected"]:
        worst = max(cycle["joints"], key=lambda j: cycle["oscillation_rms_rad_s"][j - 1])
        flags.append(
            f"limit cycle on joint(s) {', '.join(map(str, cycle['joints']))}: velocity error oscillating at "
            f"{cycle['dominant_frequency_Hz'][worst - 1]:.1f} Hz (Nyquist {cycle['nyquist_Hz']:.1f} Hz), "
            f"RMS {cycle['oscillation_rms_rad_s'][worst - 1]:.3g} rad/s"
        )
    success = ended == "completed" and not flags
    summary: dict[str, Any] = {
        "case": case,
        "ended": ended,
        "outcome": "success" if success else "failed",
        "failed_because": [] if success else ([] if ended == "completed" else [ended]) + flags,
        "success": success,
        "flags": flags,
        "simulated_s": simulated,
        "rms_position_error_m": rms_p,
        "rms_position_error_mm": rms_p * 1e3,
        "rms_orientation_error_rad": rms_phi,
        "rms_orientation_error_deg": math.degrees(rms_phi) if math.isfinite(rms_phi) else math.nan,
        "rms_window_s": window,
        "task_duration_s": task.duration_s,
        "peak_position_error_m": _peak(x_error[:, position]) if position else math.nan,
        "peak_orientation_error_rad": _peak(x_error[:, angles]) if angles else math.nan,
        "peak_position_error_after_settling_m": _peak(x_error[settled][:, position]) if position else math.nan,
        "peak_orientation_error_after_settling_rad": _peak(x_error[settled][:, angles]) if angles else math.nan,
        "settling_excluded_s": PEAK_SETTLING_S,
        "max_z_norm": float(np.max(z_norm)) if z_norm.size else math.nan,
        "max_abs_torque_Nm": np.max(np.abs(tau), axis=0).tolist() if tau.size else None,
        "peak_torque_share_of_limit": float(np.max(np.abs(tau) / limits)) if tau.size else None,
        "effort_limit_Nm": limits.tolist(),
        "torque_saturation_share": saturation,
        "speed_beyond_limit_share": beyond_speed,
        "speed_at_encoding_limit_share": encoding,
        "limit_cycle": cycle,
        "chapter_table_3": CHAPTER_TABLE_3,
    }
    if certificate is not None:
        summary["certificate"] = _certificate_checks(certificate, t, z_norm)
    if extra:
        summary.update(extra)
    return summary


def _certificate_checks(certificate: Certificate, t: np.ndarray, z_norm: np.ndarray) -> dict[str, Any]:
    point = certificate.point
    checks: dict[str, Any] = {
        "certified": certificate.certified,
        "verdict": certificate.verdict,
        "r0": certificate.task.r0,
        "initial_z_within_r0": bool(z_norm[0] <= certificate.task.r0 * (1 + 1e-9)) if z_norm.size else None,
    }
    if certificate.certified and point is not None:
        reaching = certificate.reaching or {}
        after = float(reaching.get("reaching_time_s", math.inf))
        tail = z_norm[t >= after] if math.isfinite(after) else np.array([])
        checks.update(
            {
                "sigma": point.sigma,
                "max_z_within_sigma": bool(np.max(z_norm) <= point.sigma) if z_norm.size else None,
                "ultimate_bound": certificate.ultimate_bound,
                "reaching_time_s": after,
                "tail_max_z": float(np.max(tail)) if tail.size else None,
                "tail_within_ultimate_bound": (
                    bool(np.max(tail) <= reaching.get("factor", 1.0) * (certificate.ultimate_bound or math.inf))
                    if tail.size
                    else None
                ),
                "conditional_on": "q(t) in D_q; continuous time and no friction only for the ideal case",
            }
        )
    return checks


def format_summary(summary: Mapping[str, Any]) -> str:
    """Plain-text summary of a run."""
    s = summary
    if s.get("success"):
        head = f"success ({s['ended']}, {s['simulated_s']:.2f} s simulated)"
    elif s["ended"] == "completed":
        head = f"FAILED (it ran the whole {s['simulated_s']:.2f} s, but with the flags below)"
    else:
        head = f"FAILED ({s['ended']}, {s['simulated_s']:.2f} s simulated)"
    lines = [f"Simulation case {s['case']}: {head}"]
    lines += [f"  flag: {flag}" for flag in s.get("flags", [])]
    inner = s.get("inner_loop") or {}
    if inner.get("controller_model") is not None:  # a law with a model (pi+gravity, scheduled): which one it ran
        plant = "the plant itself" if inner.get("controller_model_is_plant") else "not the plant (a perturbed arm)"
        inertia = str(inner.get("controller_model_id")).rsplit("+", 1)[-1]
        lines.append(
            f"  inner loop: {inner['architecture']}, with the nominal model {inner['controller_model']} ({inertia}),"
            f" {plant}"
        )
    lines += [
        f"  RMS(p̃) = {s['rms_position_error_mm']:.4g} mm, RMS(φ̃) = {s['rms_orientation_error_rad']:.4g} rad"
        f" ({s['rms_orientation_error_deg']:.4g} deg) over {_window_text(s)};"
        f" chapter Table 3 (units not given): {s['chapter_table_3'].get(s['case'], ['-', '-'])}",
        f"  peak |p̃| = {1e3 * s['peak_position_error_m']:.4g} mm, peak |φ̃| = {s['peak_orientation_error_rad']:.4g}"
        f" rad; max |z| = {s['max_z_norm']:.4g}",
    ]
    if s.get("peak_torque_share_of_limit") is not None:
        lines.append(
            f"  peak torque {100 * s['peak_torque_share_of_limit']:.1f} % of the drives' limit, at the limit in"
            f" {100 * s['torque_saturation_share']:.1f} % of frames"
        )
    if "frames" in s:
        f = s["frames"]
        lines.append(
            f"  frames: {f['frames_received']} received, {f['replies_sent']} replies, {f['rejected_total']} rejected,"
            f" {f['watchdog_trips']} watchdog trips" + (f", {f['lost']} lost on the way" if f.get("lost") else "")
        )
    certificate = s.get("certificate")
    if certificate:
        lines.append(f"  certificate: {certificate['verdict']}")
        if "sigma" in certificate:
            lines.append(
                f"  max |z| {s['max_z_norm']:.4g} <= σ = {certificate['sigma']:.4g}:"
                f" {certificate['max_z_within_sigma']};"
                f" tail max |z| after T = {certificate['reaching_time_s']:.3g} s: {certificate['tail_max_z']}"
                f" (ultimate bound {certificate['ultimate_bound']:.4g})"
            )
    return "\n".join(lines)


def _window_text(summary: Mapping[str, Any]) -> str:
    """The window the RMS errors are taken over, as it really was."""
    window = float(summary["rms_window_s"])
    duration = summary.get("task_duration_s")
    if duration is not None and window < float(duration) - 1e-9:
        return f"the {window:.4g} s simulated (of the task's {float(duration):.4g} s)"
    return f"t = 0 to {window:.4g} s"
