"""Benchmark of the simulator: Case B on the default task, against a bare loop of the same dynamics.

    python bench/bench_sim.py [--duration-s 20]

Prints, from one run, simulated seconds per wall second of :func:`pa10_tuning.simulation.simulate`
(Case B: RMRC at 10 ms exchanging encoded ARCNET frames with the emulated cabinet, drives' velocity PI
and Pinocchio forward dynamics at the 400 µs tick) and of a bare loop that integrates the same
Pinocchio dynamics with the same velocity PI and the same RMRC law, without frames, cabinet, drives'
modes or logging; and their ratio.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.emulator import DriveSettings
from pa10_tuning.gains import load_gains
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import load_robot
from pa10_tuning.simulation import SimulationOptions, simulate
from pa10_tuning.task import load_task


def bare_loop(duration_s: float) -> float:
    """Simulated seconds per wall second of the same physics and control laws, written plainly."""
    robot, task, gains = load_robot("pa10_7ce"), load_task("paper_line"), load_gains("paper_case_b")
    arm, model = ArmModel(robot), robot.model
    data = model.createData()
    drive = DriveSettings()
    kp, ki = np.array(drive.velocity_kp_Nm_s_per_rad), np.array(drive.velocity_ki_Nm_per_rad)
    tick, period = drive.velocity_period_s, gains.controller_period_s
    ticks_per_period = round(period / tick)
    q, qdot, integral = task.start_configuration_rad.copy(), np.zeros(7), np.zeros(7)
    start_pose = arm.pose(q)
    v_desired = np.zeros(7)
    started = time.perf_counter()
    for k in range(round(duration_s / period)):
        x_d, xdot_d, _ = task.desired(k * period, start_pose, robot.task_coordinates)
        error = x_d - arm.pose(q)
        error[3:] = (error[3:] + np.pi) % (2 * np.pi) - np.pi
        jacobian = arm.analytic_jacobian(q)
        pinv = np.linalg.pinv(jacobian)
        null = task.secondary.null_space_velocity(q, gains.null_space_gain)
        v_desired = pinv @ (xdot_d + gains.K @ error) + (np.eye(7) - pinv @ jacobian) @ null
        for _ in range(ticks_per_period):
            velocity_error = v_desired - qdot
            integral = integral + ki * velocity_error * tick
            torque = kp * velocity_error + integral
            qdot = qdot + tick * pin.aba(model, data, q, qdot, torque)
            q = q + tick * qdot
    return duration_s / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=20.0)
    args = parser.parse_args()

    robot, task, gains = load_robot("pa10_7ce"), load_task("paper_line"), load_gains("paper_case_b")
    baseline = bare_loop(args.duration_s)
    started = time.perf_counter()
    result = simulate(robot, gains, task, SimulationOptions(case="B", duration_s=args.duration_s))
    toolkit = args.duration_s / (time.perf_counter() - started)
    print(f"Case B, {args.duration_s:g} s of the default task, drive tick 400 us, frames every 10 ms")
    ended = result.summary["ended"]
    print(f"toolkit simulate (frames + cabinet + drives): {toolkit:8.1f} simulated s per wall s ({ended})")
    print(f"bare loop of the same dynamics and laws     : {baseline:8.1f} simulated s per wall s")
    print(f"ratio toolkit / bare                        : {toolkit / baseline:8.2f}")


if __name__ == "__main__":
    main()
