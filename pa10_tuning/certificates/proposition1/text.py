"""The certificate as plain text: the verdict table that ``pa10-tune certify`` prints."""

from __future__ import annotations

import math

from .certificate import Certificate
from .settings import AnalysisSettings


def format_certificate(certificate: Certificate) -> str:
    """Plain-text verdict table: conditions with margins, the bounds, required versus available γ."""
    c = certificate
    lines = [
        f"Certificate for gains '{c.gains_name}' ({c.mode} mode: {_settings_text(c.settings)})",
        f"  {c.verdict}",
        "",
    ]
    if c.analysis is not None:
        lines.append(f"  {'condition':<10} {'holds':<6} {'margin':>10}  {'required':<9} statement")
        for condition in c.conditions.values():
            margin = f"{condition.margin:.4g}" if math.isfinite(condition.margin) else "-inf"
            lines.append(
                f"  {condition.equation:<10} {'yes' if condition.holds else 'NO':<6} {margin:>10}  "
                f"{'yes' if condition.required else 'no':<9} {condition.statement}"
            )
        a = c.analysis
        split = a.split
        lines += [
            "",
            f"  split {split.strategy} at {split.parameter:.6g}: p_min = {split.p_min:.6g},"
            f" α in [{split.alpha.min():.4g}, {split.alpha.max():.4g}], γ_min = {c.gamma_available:.6g}",
            f"  λ1 = {a.lambda1:.6g} (printed P1: {a.lambda1_printed:.6g}, P1*: {a.lambda1_improved:.6g}),"
            f" λ2 = {a.lambda2:.6g}, λ3 = {a.lambda3:.6g}",
            f"  ς = ({a.varsigma[0]:.6g}, {a.varsigma[1]:.6g}, {a.varsigma[2]:.6g}), ε_max = {a.epsilon_max:.6g}",
        ]
        if c.point is not None:
            p = c.point
            lines += [
                f"  at θ = {p.theta:.6g}: η̄ = {p.eta_bar:.6g}, σ = {p.sigma:.6g}, κη̄ = {p.ultimate_bound:.6g}",
                f"  γ required = {p.gamma_required:.6g}  versus available γ_min = {c.gamma_available:.6g}"
                f"  (lower bound γ_LB = {a.gamma_lower_bound:.6g})",
            ]
        if c.optimum is not None:
            lines.append(
                f"  min over θ of γ_req = {c.optimum.gamma_required:.6g} at θ = {c.optimum.theta:.6g};"
                f" gap = {c.gap:.4g}"
            )
        if c.certified and c.reaching is not None and c.point is not None:
            time = c.reaching["reaching_time_s"]
            after = (
                "from the start (T = 0: r0 is already within the ultimate bound)"
                if time <= 0
                else f"after T <= {time:.4g} s (to {c.reaching['factor']:g} η̄)"
            )
            lines.append(
                f"  uniform bound |z(t)| <= σ = {c.point.sigma:.6g}; ultimate bound κη̄ = {c.ultimate_bound:.6g} {after}"
            )
            if c.vacuous:
                lines.append("  the certificate is VACUOUS: its bound excludes no error this arm can have")
    if c.requirement is not None:
        r = c.requirement
        lines += [
            "",
            f"  the drives' PI would need K_p >= {r['Kp_required_Nm_s_per_rad']:.4g} N m s/rad (K_i = "
            f"{r['Ki_required_Nm_per_rad']:.4g} N m/rad) for a certificate with this K;"
            f" (39) alone needs a nominal k_p > {r['eq39_k_p_lower_bound']:.4g}",
        ]
    lines += ["", "  Assumptions:"] + [f"   - {a}" for a in c.assumptions]
    lines += ["  Not covered by any certificate:"] + [f"   - {a}" for a in c.cannot_assess]
    return "\n".join(lines)


def _settings_text(settings: AnalysisSettings) -> str:
    lyap = "printed P1, (33) required" if settings.lyapunov == "printed" else "P1*"
    e1 = ", E1" if settings.null_space else ""
    return f"{lyap}, c = {settings.gamma_factor:g}, ς variant {settings.variant}{e1}"
