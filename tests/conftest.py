"""Shared fixtures: the robots are loaded once per session (loading parses the URDF)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pa10_tuning.bounds import ConfigurationDomain
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import Robot, load_robot
from pa10_tuning.task import Task, load_task
from pa10_tuning.uncertainty import Perturbation


def panda_urdf() -> Path:
    """The Franka Panda URDF shipped (as data) by the example-robot-data wheel."""
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        candidate = parent / "share" / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
        if candidate.is_file():
            return candidate
    raise FileNotFoundError("example-robot-data is not installed: pip install '.[test]'")


@pytest.fixture(scope="session")
def pa10() -> Robot:
    return load_robot("pa10_7ce")


@pytest.fixture(scope="session")
def pa10_arm(pa10: Robot) -> ArmModel:
    return ArmModel(pa10)


@pytest.fixture(scope="session")
def panda() -> Robot:
    return load_robot(panda_urdf(), tip_frame="panda_hand_tcp")


@pytest.fixture(scope="session")
def heavy(pa10: Robot) -> Robot:
    """The report's heavy arm: masses and inertias ×1.2 and a 2 kg payload 5 cm beyond the flange, no friction."""
    n = pa10.n_joints
    return Perturbation(
        mass_scale=np.full(n, 1.2), com_offset_m=np.zeros((n, 3)), inertia_scale=np.full(n, 1.2), payload_mass_kg=2.0,
        payload_com_m=np.array([0.0, 0.0, 0.05]), viscous_Nm_s_per_rad=np.zeros(n), coulomb_Nm=np.zeros(n),
        angle_quantum_rad=0.0, velocity_noise_rad_s=0.0, period_jitter_s=0.0, lost_frame_probability=0.0,
        start_offset_rad=np.zeros(n),
    ).apply(pa10)  # fmt: skip


@pytest.fixture(scope="session")
def line_task() -> Task:
    """The default task, ``paper_line`` (the chapter's line of Eq. (54))."""
    return load_task("paper_line")


@pytest.fixture(scope="session")
def domain(pa10: Robot) -> ConfigurationDomain:
    """The PA10's configuration domain D_q with the default limits."""
    return ConfigurationDomain.for_robot(pa10)


def assert_same_wire(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    """Two wire records (:attr:`SimulationResult.wire`) hold the same counts in every field and frame."""
    assert set(a) == set(b)
    for name, values in a.items():
        np.testing.assert_array_equal(values, b[name], err_msg=name)


def same_frames(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> int:
    """Leading 'C' exchanges whose counts (command and reply) are identical in the two wire records."""
    rows = min(a["frame"].size, b["frame"].size)
    same = np.ones(rows, dtype=bool)
    for name, values in a.items():
        other = b[name][:rows]
        same &= (values[:rows] == other) if values.ndim == 1 else np.all(values[:rows] == other, axis=1)
    return rows if same.all() else int(np.argmin(same))


def assert_logs_close(a: dict[str, np.ndarray], b: dict[str, np.ndarray], rows: int | None = None,
                      rtol: float = 1e-9) -> None:  # fmt: skip
    """Two simulation logs with the same entries, equal to ``rtol`` of each entry's largest value (first ``rows``)."""
    assert set(a) == set(b)
    for name, values in b.items():
        expected, got = values[:rows], a[name][:rows]
        assert got.shape == expected.shape, name
        scale = max(float(np.max(np.abs(expected))) if expected.size else 0.0, 1e-12)
        assert np.max(np.abs(got - expected), initial=0.0) <= rtol * scale, name
