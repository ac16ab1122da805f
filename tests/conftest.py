"""Shared fixtures: the robots are loaded once per session (loading parses the URDF)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pa10_tuning.model import ArmModel
from pa10_tuning.robot import Robot, load_robot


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
