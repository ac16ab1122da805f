"""Benchmark of the simulator: Case B on the default task, the three engines against a bare loop of the same dynamics.

    python bench/bench_sim.py [--duration-s 20] [--repeat 3]

Prints, from one run (each figure the best of ``--repeat`` runs, all interleaved so that a change of machine
speed hits them alike), simulated seconds per wall second of:

* :func:`pa10_tuning.simulation.simulate` with ``engine="compiled"`` (the default): the whole session in one
  native call, the RMRC at 10 ms, the cabinet, the counts on the wire, the drives' velocity PI and the
  rigid-body plant at the 400 µs tick;
* the same with ``engine="fast"``: the session, controller, codec and cabinet in Python, the drives and the
  plant in one compiled call per frame;
* the same with ``engine="reference"``: drives and Pinocchio's ABA in Python at every tick (the oracle);
* a bare loop that integrates the same Pinocchio dynamics with the same velocity PI and the same RMRC law in
  Python, without frames, cabinet, drives' modes or logging;

and the ratios to the compiled engine. Then Case A in the compiled engine for each torque-mode inner-loop
architecture (:mod:`pa10_tuning.architecture`: ``pi``, ``pi+gravity``, ``scheduled``), with the tests' healthy
synthesized set (tests/data/gains_case_a_synthesized.yaml; scheduled at ω = 30 rad/s, α = 3 1/s), beside the bare
loop and the ``pi`` run: what the nominal model's ĝ(q) and diag(M̂(q)) cost per frame. One core: the simulation is
single-threaded. The issue's target: the compiled engine at >= 200 simulated s per wall s and >= 8x the reference
in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.architecture import ARCHITECTURES
from pa10_tuning.emulator import DriveSettings
from pa10_tuning.gains import GainSet, load_gains
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import load_robot
from pa10_tuning.simulation import SimulationOptions, simulate
from pa10_tuning.task import load_task

REPOSITORY = Path(__file__).resolve().parents[1]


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


def frame_breakdown(duration_s: float) -> dict[str, float]:
    """Mean wall time per frame [µs] of the fast path's parts: the codec and the cabinet's state machine, the
    runtime controller, the compiled ticks, and the bare loop's RMRC and 25 Python ticks (same task)."""
    from pa10_tuning.emulator import Cabinet, CabinetSettings, LockstepLink, command_packet, decode_reply
    from pa10_tuning.emulator.protocol import decode_form, encode_form
    from pa10_tuning.runtime import TwoLoopController
    from pa10_tuning.simulation import RigidBodyPlant, make_engine

    robot, task, gains = load_robot("pa10_7ce"), load_task("paper_line"), load_gains("paper_case_b")
    limits = {"joint_lower_rad": tuple(robot.lower_limit_rad), "joint_upper_rad": tuple(robot.upper_limit_rad)}
    plant = RigidBodyPlant(robot, task.start_configuration_rad)
    cabinet = Cabinet(plant, CabinetSettings(**limits), engine=make_engine("fast", robot.model))
    link = LockstepLink(cabinet)
    controller = TwoLoopController(robot, gains, task, "B")
    link.exchange(controller.start_packet())
    command = controller.hold_command()
    clock = time.perf_counter
    parts = {"codec and cabinet state machine": 0.0, "runtime controller (RMRC)": 0.0, "compiled ticks": 0.0}
    frames = round(duration_s / gains.controller_period_s)
    for k in range(frames):
        start = clock()
        reply = decode_reply(decode_form(cabinet.handle_frame(encode_form(command_packet(command), "compact")),
                                         "compact").data)  # fmt: skip
        q, qdot = controller.state_from_reply(reply)
        middle = clock()
        command, _ = controller.compute(k * gains.controller_period_s, q, qdot)
        after = clock()
        link.advance(gains.controller_period_s)
        parts["codec and cabinet state machine"] += middle - start
        parts["runtime controller (RMRC)"] += after - middle
        parts["compiled ticks"] += clock() - after
    return {name: 1e6 * value / frames for name, value in parts.items()}


def toolkit(duration_s: float, engine: str) -> tuple[float, str]:
    """Simulated seconds per wall second of :func:`simulate` with ``engine``, and how the run ended."""
    robot, task, gains = load_robot("pa10_7ce"), load_task("paper_line"), load_gains("paper_case_b")
    options = SimulationOptions(case="B", duration_s=duration_s, engine=engine)
    started = time.perf_counter()
    result = simulate(robot, gains, task, options)
    rate = duration_s / (time.perf_counter() - started)
    return rate, f"{result.summary['ended']}, engine {result.summary['engine']}"


#: The scheduled law's gains per unit inertia in the bench (as tests/test_architecture_engines.py runs them).
OMEGA_PER_S, ALPHA_PER_S = 30.0, 3.0


def architecture_gains() -> dict[str, GainSet]:
    """The Case A sets timed per architecture: the tests' synthesized set with each law."""
    base = load_gains(REPOSITORY / "tests" / "data" / "gains_case_a_synthesized.yaml")
    omega = np.full(7, OMEGA_PER_S)
    return {
        "pi": base,
        "pi+gravity": dataclasses.replace(base, architecture="pi+gravity"),
        "scheduled": dataclasses.replace(base, architecture="scheduled", Kp=omega, Ki=ALPHA_PER_S * omega),
    }


def architecture_rate(duration_s: float, gains: GainSet) -> tuple[float, str]:
    """Simulated seconds per wall second of Case A in the compiled engine with ``gains``, and how the run ended."""
    robot, task = load_robot("pa10_7ce"), load_task("paper_line")
    options = SimulationOptions(case="A", duration_s=duration_s, engine="compiled")
    started = time.perf_counter()
    result = simulate(robot, gains, task, options)
    rate = duration_s / (time.perf_counter() - started)
    summary = result.summary
    return rate, f"{summary['ended']}, engine {summary['engine']}, RMS {summary['rms_position_error_mm']:.3f} mm"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each; the best is reported (default 3)")
    args = parser.parse_args()

    toolkit(0.1, "compiled")  # compile (or load) the libraries before timing
    toolkit(0.1, "fast")
    sets = architecture_gains()
    for gains in sets.values():
        architecture_rate(0.1, gains)
    compiled, fast, reference, bare = 0.0, 0.0, 0.0, 0.0
    by_architecture = dict.fromkeys(ARCHITECTURES, 0.0)
    architecture_ended: dict[str, str] = {}
    parts: dict[str, float] = {}
    parts_frame = math.inf  # the fast frame [µs] timed next to the breakdown of the repeat where it was least
    for _ in range(args.repeat):
        rate, compiled_ended = toolkit(args.duration_s, "compiled")
        compiled = max(compiled, rate)
        breakdown = frame_breakdown(min(args.duration_s, 10.0))
        rate, fast_ended = toolkit(args.duration_s, "fast")  # right after its breakdown: the same load
        fast = max(fast, rate)
        if 1e4 / rate < parts_frame:
            parts, parts_frame = breakdown, 1e4 / rate
        rate, reference_ended = toolkit(args.duration_s, "reference")
        reference = max(reference, rate)
        bare = max(bare, bare_loop(args.duration_s))
        for name, gains in sets.items():
            rate, architecture_ended[name] = architecture_rate(args.duration_s, gains)
            by_architecture[name] = max(by_architecture[name], rate)
    print(f"Case B, {args.duration_s:g} s of the default task, drive tick 400 us, frames every 10 ms,")
    print(f"best of {args.repeat} interleaved runs each, one core")
    print(f"simulate, compiled engine (the whole loop)  : {compiled:8.1f} simulated s per wall s ({compiled_ended})")
    print(f"simulate, fast engine (compiled ticks)      : {fast:8.1f} simulated s per wall s ({fast_ended})")
    print(f"simulate, reference engine (Python)         : {reference:8.1f} simulated s per wall s ({reference_ended})")
    print(f"bare Python loop of the same dynamics, laws : {bare:8.1f} simulated s per wall s")
    print(f"ratio compiled / reference                  : {compiled / reference:8.2f}  (target >= 8)")
    print(f"ratio compiled / fast                       : {compiled / fast:8.2f}")
    print(f"ratio compiled / bare                       : {compiled / bare:8.2f}")
    print(f"ratio fast / reference                      : {fast / reference:8.2f}")
    print(f"compiled engine: {1e6 / (100 * compiled):.1f} us per 10 ms frame (target: >= 200 simulated s per wall s)")
    print(f"per frame of the fast path ({parts_frame:.0f} us in all, 10 ms simulated each; its parts timed apart):")
    for name, value in parts.items():
        print(f"  {name:45s}: {value:7.1f} us")
    print(f"  {'logging, checks and the session loop (the rest)':45s}: {parts_frame - sum(parts.values()):7.1f} us")
    print(f"  the bare loop's whole frame, for comparison  : {1e6 / (100 * bare):7.1f} us")
    print(f"Case A, compiled engine, {args.duration_s:g} s of the default task, per inner-loop architecture")
    print(
        f"(tests/data/gains_case_a_synthesized.yaml; scheduled at w = {OMEGA_PER_S:g} rad/s,"
        f" a = {ALPHA_PER_S:g} 1/s; the bare loop is Case B's):"
    )
    for name, rate in by_architecture.items():
        print(f"  {name:11s}: {rate:8.1f} simulated s per wall s, {1e6 / (100 * rate):6.1f} us per frame,"
              f" x{rate / bare:6.1f} the bare loop, x{rate / by_architecture['pi']:5.2f} pi"
              f" ({architecture_ended[name]})")  # fmt: skip


if __name__ == "__main__":
    main()
