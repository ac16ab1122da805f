"""The verdict of the frozen-configuration certificate and what it rests on: which check was made at which
configurations (docs/theory.md §15.5), per arm and over every arm."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..per_axis import MarginRequirement
from .configurations import ConfigurationSet
from .lyapunov import LyapunovResult
from .margins import Margins


@dataclass(frozen=True)
class InnerLoopTerms:
    """What a certificate says of the inner loop it linearised (docs/theory.md §16, A3;
    :func:`~.text.inner_loop_terms`).

    Attributes:
        architecture: The law (:data:`~pa10_tuning.architecture.ARCHITECTURES`).
        law: The law in one line.
        controller_model, controller_model_hash: The nominal model's name and files' hash (None for ``pi``, or when
            each arm is its own model).
        controller_model_id: Its files' hash and inertial digest (:func:`~.model_terms.controller_model_id`).
        assumption: That the model is evaluated at the measured q every frame, and which model it is ("" for ``pi``).
        covers, does_not_cover: The lines the law adds to what the certificate covers and does not.
    """

    architecture: str = "pi"
    law: str = ""
    controller_model: str | None = None
    controller_model_hash: str | None = None
    controller_model_id: str | None = None
    assumption: str = ""
    covers: tuple[str, ...] = ()
    does_not_cover: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The law and its model, for results files (the covers lines are in the certificate's own lists)."""
        return {"architecture": self.architecture, "law": self.law, "controller_model": self.controller_model,
                "controller_model_hash": self.controller_model_hash, "controller_model_id": self.controller_model_id,
                "assumption": self.assumption or None}  # fmt: skip


@dataclass(frozen=True)
class Check:
    """One check and where it was made.

    Attributes:
        name: What was checked.
        domain, path: At how many configurations of D_q and of the task's path.
        required: Whether it enters the verdict.
        passed: Its outcome where it was made (None: not made).
        note: What it is a property of, when not of the gains alone.
    """

    name: str
    domain: int
    path: int
    required: bool
    passed: bool | None
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"check": self.name, "domain_configurations": self.domain, "path_configurations": self.path,
                "configurations": self.domain + self.path, "required": self.required, "passed": self.passed,
                "note": self.note}  # fmt: skip


@dataclass(frozen=True)
class Extreme:
    """The worst value of a check over the configurations and channels, and where.

    Attributes:
        value: The value (inf/0 when nothing limits it).
        configuration: Its index in the configuration set (None when nowhere).
        channel: The joint (1-based), when per channel.
        frequency_rad_s: The crossover or peak frequency [rad/s], when there is one.
    """

    value: float
    configuration: int | None = None
    channel: int | None = None
    frequency_rad_s: float | None = None


@dataclass(frozen=True, eq=False)
class LinearCertificate:
    """The verdict of the frozen-configuration certificate on one arm and everything it rests on (:meth:`to_json`).

    Attributes:
        certified: Every required check passed at every configuration it names.
        case: ``A`` or ``B``; arm: the arm's name (``nominal`` unless a perturbed arm).
        configurations: The sampled configurations.
        radii: ρ(A(q*)) per RMRC period at each configuration, (D + P,), read-only.
        breaking_points: Name → :class:`~.margins.Margins` at every configuration.
        requirement: The required loop-at-a-time margins; disk_margin_required: the required α (None: reported).
        rho_max_required: The required largest spectral radius (None: below 1).
        lyapunov: The Lyapunov search over the path configurations.
        uniform_K_gain_margin: The factor on all of K at which a loop loses stability: ``domain`` and ``path``
            (:class:`Extreme` over each set).
        slowest_mode: ``rho``, ``decay_time_s``, ``kind``, ``per`` at the worst configuration.
        predicted_peak_error: The prediction (:func:`~.prediction.predict`), or its keys at None.
        checks: What was checked where.
        reasons: Why not certified (empty when certified).
        statement, covers, does_not_cover: The verdict in words.
        period_s: The RMRC period [s].
        inner_loop: The inner law the loops were linearised with and the controller model it evaluates
            (:func:`~.text.inner_loop_terms`: ``architecture``, ``law``, ``controller_model``,
            ``controller_model_hash``, ``controller_model_id``, ``assumption``); empty when not given.
    """

    certified: bool
    case: str
    arm: str
    configurations: ConfigurationSet
    radii: np.ndarray
    breaking_points: dict[str, Margins]
    requirement: MarginRequirement
    disk_margin_required: float | None
    rho_max_required: float | None
    lyapunov: LyapunovResult
    uniform_K_gain_margin: dict[str, Extreme]
    slowest_mode: dict[str, Any]
    predicted_peak_error: dict[str, Any]
    checks: tuple[Check, ...]
    reasons: tuple[str, ...]
    statement: str
    covers: tuple[str, ...]
    does_not_cover: tuple[str, ...]
    period_s: float
    inner_loop: InnerLoopTerms = field(default_factory=InnerLoopTerms)

    def __post_init__(self) -> None:
        radii = np.array(self.radii, dtype=float)
        radii.setflags(write=False)
        object.__setattr__(self, "radii", radii)

    # --- what the checks found --------------------------------------------------------------------------------

    @property
    def stable(self) -> bool:
        """Every sampled frozen loop is stable."""
        return bool(np.all(self.radii < 1.0))

    def q(self, index: int | None) -> list[float] | None:
        return None if index is None else self.configurations.all[index].tolist()

    def gain_extreme(self, point: str | None = None) -> Extreme:
        """The smallest loop-at-a-time gain margin (both ways) over the configurations and channels of one
        breaking point (default: all), and where."""
        best = Extreme(math.inf)
        for name, m in self.breaking_points.items():
            if point is not None and name != point:
                continue
            margin = m.gain_margin
            k, i = np.unravel_index(int(np.argmin(margin)), margin.shape)
            if margin[k, i] < best.value:
                upper = m.gain_upper[k, i] <= margin[k, i] * (1 + 1e-12)
                w = m.gain_upper_frequency_rad_s[k, i] if upper else m.gain_lower_frequency_rad_s[k, i]
                best = Extreme(float(margin[k, i]), int(k), int(i) + 1, float(w))
        return best

    def phase_extreme(self, point: str | None = None) -> Extreme:
        """The smallest phase margin [deg] over the configurations and channels, and where."""
        best = Extreme(math.inf)
        for name, m in self.breaking_points.items():
            if point is not None and name != point:
                continue
            k, i = np.unravel_index(int(np.argmin(m.phase_deg)), m.phase_deg.shape)
            if m.phase_deg[k, i] < best.value:
                best = Extreme(float(m.phase_deg[k, i]), int(k), int(i) + 1, float(m.phase_frequency_rad_s[k, i]))
        return best

    def disk_extreme(self, point: str | None = None) -> Extreme:
        """The smallest disk margin α over the configurations, and where."""
        best = Extreme(math.inf)
        for name, m in self.breaking_points.items():
            if (point is not None and name != point) or not np.isfinite(m.disk).any():
                continue
            k = int(np.nanargmin(m.disk))
            if m.disk[k] < best.value:
                best = Extreme(float(m.disk[k]), k, None, float(m.disk_frequency_rad_s[k]))
        return best

    def worst_point(self, kind: str) -> str | None:
        """The breaking point of the smallest ``gain``, ``phase`` or ``disk`` margin."""
        extremes = {name: getattr(self, f"{kind}_extreme")(name).value for name in self.breaking_points}
        return min(extremes, key=extremes.__getitem__) if extremes else None

    def short(self) -> np.ndarray:
        """The configurations (indices) where some breaking point misses the loop-at-a-time requirement (or the
        required disk margin)."""
        mask = np.zeros(self.configurations.count, dtype=bool)
        for m in self.breaking_points.values():
            mask |= m.short(self.requirement.gain_margin, self.requirement.phase_margin_deg)
            if self.disk_margin_required is not None:
                mask |= m.disk < self.disk_margin_required
        return np.nonzero(mask)[0]

    def unstable(self) -> np.ndarray:
        """The configurations (indices) where the frozen loop is unstable."""
        return np.nonzero(self.radii >= 1.0)[0]

    # --- summaries, as JSON and the callers show them --------------------------------------------------------

    @property
    def spectral_radius(self) -> dict[str, Any]:
        domain = len(self.configurations.domain)
        worst = int(np.argmax(self.radii))
        on_path = self.radii[domain:]
        return {"max": float(self.radii.max()), "at_q": self.q(worst), "at_configuration": worst,
                "along_task_max": float(on_path.max()) if on_path.size else None}  # fmt: skip

    @property
    def common_lyapunov(self) -> dict[str, Any]:
        return self.lyapunov.to_json(f"the {len(self.configurations.path)} configurations of the task path")

    @property
    def margins(self) -> dict[str, Any]:
        """The margins' summary (the JSON's ``margins``, :func:`margin_summary`)."""
        return margin_summary(self)

    def to_json(self) -> dict[str, Any]:
        return certificate_document(self)

    def verdict(self) -> dict[str, Any]:
        """The arm's verdict in a few numbers, as the gain files' provenance and the report show it."""
        gain, phase, disk = self.gain_extreme(), self.phase_extreme(), self.disk_extreme()
        return {
            "certified": self.certified, "reasons": list(self.reasons), "spectral_radius": float(self.radii.max()),
            "gain_margin_min": gain.value, "phase_margin_deg_min": phase.value, "disk_margin_min": disk.value,
            "lyapunov_rho": self.lyapunov.rho if self.lyapunov.found else None,
            "lyapunov_route": self.lyapunov.route or None,
            "configurations": self.configurations.count,
            "checked": {c.name: c.domain + c.path for c in self.checks},
            "architecture": self.inner_loop.architecture,
            "controller_model_id": self.inner_loop.controller_model_id,
        }  # fmt: skip


def margin_summary(certificate: LinearCertificate) -> dict[str, Any]:
    """The margins' summary of a certificate (the JSON's ``margins``): the smallest loop-at-a-time and disk
    margins, where, per breaking point, and every configuration below the requirement."""
    gain, phase = certificate.gain_extreme(), certificate.phase_extreme()
    disk = certificate.disk_extreme()
    per_point: dict[str, Any] = {}
    for name, m in certificate.breaking_points.items():
        g, p, d = certificate.gain_extreme(name), certificate.phase_extreme(name), certificate.disk_extreme(name)
        per_point[name] = {
            "gain_margin_min": g.value, "gain_margin_channel": g.channel,
            "gain_margin_at_q": certificate.q(g.configuration), "gain_margin_frequency_rad_s": g.frequency_rad_s,
            "phase_margin_deg_min": p.value, "phase_margin_channel": p.channel,
            "phase_margin_at_q": certificate.q(p.configuration), "phase_margin_frequency_rad_s": p.frequency_rad_s,
            "disk_margin_min": d.value, "disk_gain_margin": _disk_gain(d.value),
            "disk_phase_margin_deg": _disk_phase(d.value), "disk_margin_at_q": certificate.q(d.configuration),
            "disk_margin_frequency_rad_s": d.frequency_rad_s,
            "configurations": m.count, "confirmed_by_eigenvalues": int(m.confirmed.sum()),
            "rescanned": int(m.rescanned.sum()), "period_s": m.period_s,
            "short_of_requirement": int(m.short(certificate.requirement.gain_margin,
                                                certificate.requirement.phase_margin_deg).sum()),
        }  # fmt: skip
        if name == "drive torque":
            per_point[name]["note"] = next((c.note for c in certificate.checks
                                            if c.name.startswith("drive torque") and c.note), DRIVE_NOTE)  # fmt: skip
    below = []
    for index in certificate.short():
        worst_g = min(float(m.smallest_gain[index]) for m in certificate.breaking_points.values())
        worst_p = min(float(m.smallest_phase[index]) for m in certificate.breaking_points.values())
        worst_d = min(float(m.disk[index]) for m in certificate.breaking_points.values())
        below.append({"configuration": int(index), "q": certificate.q(int(index)),
                      "from_task_path": certificate.configurations.from_path(int(index)), "gain_margin": worst_g,
                      "phase_margin_deg": worst_p, "disk_margin": worst_d})  # fmt: skip
    uniform = certificate.uniform_K_gain_margin
    return {
        "gain_margin_min": gain.value if certificate.breaking_points else None,
        "phase_margin_deg_min": phase.value if certificate.breaking_points else None,
        "at_q": certificate.q(gain.configuration), "at_breaking_point": certificate.worst_point("gain"),
        "phase_at_q": certificate.q(phase.configuration), "phase_at_breaking_point": certificate.worst_point("phase"),
        "disk_margin_min": disk.value if certificate.breaking_points else None,
        "disk_at_breaking_point": certificate.worst_point("disk"), "disk_at_q": certificate.q(disk.configuration),
        "disk_margin_required": certificate.disk_margin_required,
        "gain_margin_required": certificate.requirement.gain_margin,
        "phase_margin_deg_required": certificate.requirement.phase_margin_deg,
        "configurations": certificate.configurations.count if certificate.breaking_points else 0,
        "per_breaking_point": per_point, "below_requirement": below,
        "uniform_K_gain_margin_along_task": uniform["path"].value if "path" in uniform else None,
        "uniform_K_gain_margin_domain_worst": uniform["domain"].value if "domain" in uniform else None,
        "uniform_K_gain_margin": min((e.value for e in uniform.values()), default=None),
    }  # fmt: skip


def certificate_document(certificate: LinearCertificate) -> dict[str, Any]:
    """The certificate as JSON (schema ``pa10_tuning.linear_certificate`` version 2)."""
    from ...fileio import jsonable

    return jsonable(  # type: ignore[no-any-return]
        {
            "schema": "pa10_tuning.linear_certificate",
            "schema_version": 2,
            "certified": certificate.certified,
            "case": certificate.case,
            "arm": certificate.arm,
            "rho_max_required": certificate.rho_max_required,
            "spectral_radius": certificate.spectral_radius,
            "common_lyapunov": certificate.common_lyapunov,
            "margins": certificate.margins,
            "slowest_mode": certificate.slowest_mode,
            "predicted_peak_error": certificate.predicted_peak_error,
            "configurations": certificate.configurations.describe(),
            "checked": [c.to_json() for c in certificate.checks],
            "reasons": list(certificate.reasons),
            "statement": certificate.statement,
            "inner_loop": certificate.inner_loop.to_json(),
            "covers": list(certificate.covers),
            "does_not_cover": list(certificate.does_not_cover),
            "per_configuration": {
                "spectral_radius": certificate.radii.tolist(),
                "from_task_path": [
                    certificate.configurations.from_path(i) for i in range(certificate.configurations.count)
                ],
                "gain_margin": np.min([m.smallest_gain for m in certificate.breaking_points.values()], axis=0).tolist()
                if certificate.breaking_points
                else [],
                "phase_margin_deg": np.min(
                    [m.smallest_phase for m in certificate.breaking_points.values()], axis=0
                ).tolist()
                if certificate.breaking_points
                else [],
            },
        }
    )


#: What the drive-torque margins are a property of.
DRIVE_NOTE = ("a property of the drives' assumed PI gains (the emulator's choice, not Mitsubishi's data) and of the "
              "arm: it does not depend on K")  # fmt: skip


def _disk_gain(alpha: float) -> float:
    return math.inf if not math.isfinite(alpha) or alpha >= 2 else (1 + alpha / 2) / (1 - alpha / 2)


def _disk_phase(alpha: float) -> float:
    return 90.0 if not math.isfinite(alpha) else math.degrees(2 * math.atan(alpha / 2))


@dataclass(frozen=True, eq=False)
class ArmVerdicts:
    """The certificate on every arm a gain set must hold on (the nominal arm first).

    Attributes:
        certificates: Arm name → its :class:`LinearCertificate`.
        lyapunov_skipped: Why the semidefinite program was not solved where it was not (empty if it was or was
            not needed).
    """

    certificates: dict[str, LinearCertificate]
    lyapunov_skipped: str = ""
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def certified(self) -> bool:
        """Certified on every arm."""
        return bool(self.certificates) and all(c.certified for c in self.certificates.values())

    @property
    def nominal(self) -> LinearCertificate | None:
        return self.certificates.get("nominal")

    def failing(self) -> list[str]:
        return [name for name, c in self.certificates.items() if not c.certified]

    def to_json(self) -> dict[str, Any]:
        arms = {name: c.verdict() for name, c in self.certificates.items()}
        return {"certified_on_every_arm": self.certified, "arms": arms, "lyapunov_skipped": self.lyapunov_skipped}
