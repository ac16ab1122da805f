"""Benchmark of the bounds stage against a bare single-core loop making the same calls.

    python bench/bench_bounds.py [--samples 1000000] [--baseline-samples 20000] [--robot pa10_7ce]

Prints, from one run: samples per second of ``compute_model_bounds`` (all cores, batched numpy,
refinement included) and of a bare loop that makes the same Pinocchio calls and the same numpy
algebra one configuration at a time on one core (no refinement), their ratio, the toolkit's wall
time and its peak resident memory (this process and its workers).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.bounds import ConfigurationDomain, SamplingOptions, compute_model_bounds
from pa10_tuning.model import analytic_jacobian_partials, euler_rate_matrix_inverse, pseudo_inverse_partials
from pa10_tuning.robot import load_robot


def _tensor_over_bound(tensor: np.ndarray) -> float:
    a, b, c = tensor.shape
    grams = (
        tensor.reshape(a, b * c) @ tensor.reshape(a, b * c).T,
        np.swapaxes(tensor, 0, 1).reshape(b, a * c) @ np.swapaxes(tensor, 0, 1).reshape(b, a * c).T,
        tensor.reshape(a * b, c).T @ tensor.reshape(a * b, c),
    )
    return float(np.sqrt(min(np.linalg.eigvalsh(g)[-1] for g in grams)))


def bare_loop(robot, domain: ConfigurationDomain, samples: int, seed: int) -> float:
    """Samples per second of a plain per-configuration loop over the same quantities."""
    model, data = robot.model, robot.model.createData()
    tip, frame, n, rows = robot.tip_frame_id, pin.LOCAL_WORLD_ALIGNED, robot.n_joints, list(robot.task_rows)
    unit = np.eye(n)
    rng = np.random.default_rng(seed)
    extremes = dict.fromkeys(("lmin", "lmax", "kc", "kg", "kj", "kjp", "kh", "kdp"), 0.0)
    extremes["lmin"] = np.inf
    started = time.perf_counter()
    for _ in range(samples):
        q = domain.lower_rad + (domain.upper_rad - domain.lower_rad) * rng.random(n)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        eig = np.linalg.eigvalsh(mass)
        coriolis = np.stack([pin.computeCoriolisMatrix(model, data, q, e) for e in unit], axis=-1)
        gravity = pin.computeGeneralizedGravity(model, data, q)
        geometric = pin.computeFrameJacobian(model, data, q, tip, frame).copy()
        rotation = data.oMf[tip].rotation
        phi = np.array(
            [
                np.arctan2(rotation[1, 0], rotation[0, 0]),
                np.arctan2(-rotation[2, 0], np.hypot(rotation[0, 0], rotation[1, 0])),
                np.arctan2(rotation[2, 1], rotation[2, 2]),
            ]
        )
        partials = np.empty((n, 6, n))
        for k in range(n):
            pin.computeJointJacobiansTimeVariation(model, data, q, unit[k])
            pin.updateFramePlacements(model, data)
            partials[k] = pin.getFrameJacobianTimeVariation(model, data, tip, frame)
        t_inv = euler_rate_matrix_inverse(phi)
        full = np.vstack([geometric[:3], t_inv @ geometric[3:]])
        jacobian = full[rows]
        singular = np.linalg.svd(jacobian, compute_uv=False)
        extremes["lmin"] = min(extremes["lmin"], eig[0])
        extremes["lmax"] = max(extremes["lmax"], eig[-1])
        extremes["kc"] = max(extremes["kc"], _tensor_over_bound(coriolis))
        extremes["kg"] = max(extremes["kg"], float(np.linalg.norm(gravity)))
        if singular[-1] < domain.s_min or abs(np.cos(phi[1])) < domain.c_min:
            continue
        jacobian_partials = analytic_jacobian_partials(geometric, partials, phi, full)[:, rows, :]
        pinv_partials = pseudo_inverse_partials(jacobian, jacobian_partials)
        extremes["kj"] = max(extremes["kj"], singular[0])
        extremes["kjp"] = max(extremes["kjp"], 1 / singular[-1])
        extremes["kh"] = max(extremes["kh"], _tensor_over_bound(jacobian_partials))
        extremes["kdp"] = max(extremes["kdp"], _tensor_over_bound(pinv_partials))
    return samples / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="pa10_7ce")
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--baseline-samples", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    robot = load_robot(args.robot)
    domain = ConfigurationDomain.for_robot(robot)
    baseline = bare_loop(robot, domain, args.baseline_samples, args.seed)

    started = time.perf_counter()
    bounds = compute_model_bounds(robot, domain, SamplingOptions(samples=args.samples, seed=args.seed))
    wall = time.perf_counter() - started
    toolkit = args.samples / wall
    peak_mib = (
        max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
        / 1024
    )

    print(f"robot {robot.name}, {bounds.workers} worker(s), batch {bounds.batch_size}")
    print(f"bare single-core loop : {baseline:10.0f} samples/s  ({args.baseline_samples} samples)")
    print(f"toolkit bounds stage  : {toolkit:10.0f} samples/s  ({args.samples} samples, refinement included)")
    print(f"ratio toolkit / bare  : {toolkit / baseline:10.2f}")
    print(f"toolkit wall time     : {wall:10.1f} s")
    print(f"peak resident memory  : {peak_mib:10.0f} MiB (largest single process)")


if __name__ == "__main__":
    main()
