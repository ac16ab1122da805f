"""Benchmark of ``verify`` (the frozen-configuration certificate) against today's eigenvalue-scan margins.

    python bench/bench_verify.py [--configurations 500] [--task-configurations 100] [--scan-configurations 10]
                                 [--k-position 12.95] [--k-orientation 17.11]

On the PA10-7CE with the default task, one Case B gain set (default: the README's recommended set), one core
(the BLAS threads are set to 1 before numpy loads):

1. the certificate on the four arms (nominal, masses and inertias ×0.8 and ×1.2, 2 kg payload): ρ, the
   loop-at-a-time margins of both breaking points and the disk margins at every one of the 500 + 100
   configurations, the Lyapunov function (the cheap routes, then the semidefinite program only where they fail),
   from a cold cache; per arm, the screen and the program;
2. the same again with the plants and the Lyapunov matrices kept (what a synthesis round sees);
3. the baseline, measured in the same run: today's eigenvalue scan (gain bisection on the closed loop's spectral
   radius and a 5° phase scan, :mod:`pa10_tuning.certificates.linear.scan`) of both breaking points at
   ``--scan-configurations`` of the same configurations, per configuration, beside the new margins per
   configuration, and the ratio; the two methods' largest relative difference there.

Wall time and process CPU time are printed; the machine may be shared, so CPU time is the one-core figure.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.bounds import ConfigurationDomain  # noqa: E402
from pa10_tuning.certificates import linear  # noqa: E402
from pa10_tuning.gains import load_gains  # noqa: E402
from pa10_tuning.robot import load_robot  # noqa: E402
from pa10_tuning.task import load_task  # noqa: E402
from pa10_tuning.tracking import every_arm  # noqa: E402


class Clock:
    """Wall and process CPU time of a block."""

    def __enter__(self) -> Clock:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *_: object) -> None:
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu

    def __str__(self) -> str:
        return f"{self.wall:7.2f} s wall, {self.cpu:7.2f} s CPU"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configurations", type=int, default=500)
    parser.add_argument("--task-configurations", type=int, default=100)
    parser.add_argument("--scan-configurations", type=int, default=10)
    parser.add_argument("--k-position", type=float, default=12.95, help="K of x, y, z [1/s]")
    parser.add_argument("--k-orientation", type=float, default=17.11, help="K of the angles [1/s]")
    args = parser.parse_args()

    robot, task = load_robot("pa10_7ce"), load_task("paper_line")
    domain = ConfigurationDomain.for_robot(robot)
    gains = dataclasses.replace(
        load_gains("paper_case_b"), K=np.diag([args.k_position] * 3 + [args.k_orientation] * 3), null_space_gain=2.5
    )
    arms = every_arm(robot, 2.0)
    options = linear.VerifyOptions(case="B", configurations=args.configurations,
                                   task_configurations=args.task_configurations)  # fmt: skip
    counts = f"{args.configurations} + {args.task_configurations} configurations"
    print(f"PA10-7CE, task paper_line, case B, K = {args.k_position:g} / {args.k_orientation:g} 1/s, {counts}, "
          f"{len(arms)} arms, one BLAS thread")  # fmt: skip

    with Clock() as sampling:
        configurations = linear.configuration_set(robot, gains, task, domain, args.configurations,
                                                  args.task_configurations, 0)  # fmt: skip
    print(f"configuration set (once per robot and task):            {sampling}")

    cache, hints = linear.PlantCache(), linear.LyapunovHints()
    with Clock() as cold:
        verdicts = linear.verify_arms(arms, gains, task, domain, options, configurations=configurations, cache=cache,
                                      hints=hints)  # fmt: skip
    print(
        f"verify on {len(arms)} arms, cold (plants built, drive margins computed): {cold}, "
        f"{cold.cpu / len(arms):.2f} s CPU per arm [target <= 5 s per arm]"
    )
    for name, seconds in verdicts.timings_s.items():
        print(f"    {name:45s} {seconds:6.2f} s wall")
    for name, certificate in verdicts.certificates.items():
        gain, phase, disk = certificate.gain_extreme(), certificate.phase_extreme(), certificate.disk_extreme()
        print(f"    {name:30s} {'CERTIFIED' if certificate.certified else 'not certified':14s} GM {gain.value:.3g}, "
              f"PM {phase.value:.3g}°, disk α {disk.value:.3g}, Lyapunov by "
              f"{certificate.lyapunov.route or 'none'}; checked: "
              + ", ".join(f"{c.name} {c.domain + c.path}" for c in certificate.checks))  # fmt: skip
    with Clock() as warm:
        linear.verify_arms(arms, gains, task, domain, options, configurations=configurations, cache=cache, hints=hints)
    print(
        f"verify on {len(arms)} arms, warm (plants and Lyapunov matrices kept):   {warm}, "
        f"{warm.cpu / len(arms):.2f} s CPU per arm"
    )

    # --- margins per configuration: the new method against today's scan, the same configurations ---------------
    nominal = robot
    key = linear.PlantKey.of(options, gains, task)
    plants = linear.build_plants(nominal, configurations.all, key)
    loops = [p.close(gains) for p in plants]
    names = list(loops[0].breaking_points)
    with Clock() as new:
        computed = {n: linear.loop_margins([loop.breaking_points[n] for loop in loops]) for n in names}
    per_new = new.cpu / len(loops)
    picks = np.linspace(0, len(loops) - 1, args.scan_configurations).round().astype(int)
    with Clock() as scan:
        scanned = {n: [linear.scan_point(loops[i].breaking_points[n]) for i in picks] for n in names}
    per_scan = scan.cpu / len(picks)
    difference = 0.0
    for n in names:
        for row, i in enumerate(picks):
            _, upper, phase = scanned[n][row].T
            m = computed[n]
            for old, value in ((upper, m.gain_upper[i]), (phase, m.phase_deg[i])):
                finite = np.isfinite(old) & (old < 1e3)
                if finite.any():
                    difference = max(difference, float(np.max(np.abs(value[finite] - old[finite]) / old[finite])))
    print(
        f"margins of both breaking points, new (every channel, disk margin, eigenvalue confirmation): {new} for "
        f"{len(loops)} configurations = {1e3 * per_new:.2f} ms CPU per configuration"
    )
    print(
        f"margins of both breaking points, today's eigenvalue scan (baseline, same run):            {scan} for "
        f"{len(picks)} configurations = {1e3 * per_scan:.1f} ms CPU per configuration"
    )
    print(
        f"ratio: {per_scan / per_new:.0f}x faster per configuration [target >= 20x]; the scan at all "
        f"{len(loops)} configurations would take {per_scan * len(loops):.0f} s CPU per arm; largest relative "
        f"difference of the upper gain and phase margins at the scanned configurations: {difference:.1e}"
    )
    ok = cold.cpu / len(arms) <= 5.0 and per_scan / per_new >= 20 and math.isfinite(difference)
    print("targets met" if ok else "targets NOT all met")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
