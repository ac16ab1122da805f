"""Benchmark of a Monte Carlo campaign: Case B on the default task, Dask on all cores against one process.

    python bench/bench_campaign.py [--runs 1000] [--baseline-runs 20] [--duration-s 20] [--workers W]

Prints, from one run:

* the campaign: ``--runs`` runs of the chapter's Case B gains on the default task with the shipped
  uncertainty file ``pa10_default``, on a Dask ``LocalCluster`` with ``--workers`` processes (default one per
  core), wall time from the first submitted chunk to the summary (the cluster's start-up is printed apart);
* the bare baseline: the same runs' first ``--baseline-runs`` in this one process, without Dask;
* the throughput of both and the parallel efficiency, campaign / (workers x single process);
* the Dask tasks: how many, and how long one lasts on average (its runs' wall time).

Both use the default engine (``compiled``; ``--engine`` to choose another). The issue's target: 1000 runs x
20 s of Case B in at most 3 minutes on the 2-core machine, an efficiency of at least 0.8, and Dask tasks of at
least 100 ms each (Dask's overhead is about 1 ms per task).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.campaign import (
    CampaignInputs,
    CampaignSpec,
    local_cluster,
    read_table,
    run_campaign,
    run_campaign_serially,
    task_groups,
)
from pa10_tuning.gains import load_gains
from pa10_tuning.robot import load_robot
from pa10_tuning.task import load_task
from pa10_tuning.uncertainty import load_uncertainty


def inputs(runs: int, duration_s: float, engine: str) -> CampaignInputs:
    return CampaignInputs(
        load_robot("pa10_7ce"), load_gains("paper_case_b"), load_task("paper_line"), load_uncertainty("pa10_default"),
        CampaignSpec(runs=runs, case="B", duration_s=duration_s, seed=0, chunk_size=10, engine=engine),
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--baseline-runs", type=int, default=20)
    parser.add_argument("--duration-s", type=float, default=20.0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--engine", default="compiled", choices=("compiled", "fast", "reference"))
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as folder:
        baseline = inputs(args.baseline_runs, args.duration_s, args.engine)
        started = time.perf_counter()
        run_campaign_serially(baseline, Path(folder) / "serial")
        single = args.baseline_runs / (time.perf_counter() - started)

        from dask.distributed import Client

        started = time.perf_counter()
        cluster = local_cluster(args.workers)  # the campaign's own local cluster
        client = Client(cluster)
        client.run(lambda: __import__("pa10_tuning.simulation"))  # workers import the toolkit before timing
        startup = time.perf_counter() - started
        campaign = inputs(args.runs, args.duration_s, args.engine)
        started = time.perf_counter()
        summary = run_campaign(campaign, Path(folder) / "dask", scheduler=cluster.scheduler_address, progress=True)
        wall = time.perf_counter() - started
        client.close()
        cluster.close()
        tasks = len(task_groups(campaign, campaign.spec.chunks, args.workers))
        run_seconds = float(read_table(Path(folder) / "dask")["wall_time_s"].sum())
    rate = args.runs / wall
    simulated = args.runs * args.duration_s
    lines = [
        f"Case B, {args.duration_s:g} s of the default task per run, uncertainty pa10_default, {args.engine} engine",
        f"single process, no Dask ({args.baseline_runs} runs): {single:7.3f} runs/s"
        f" ({single * args.duration_s:.1f} simulated s per s)",
        f"Dask LocalCluster, {args.workers} workers ({args.runs} runs): {rate:7.3f} runs/s"
        f" ({simulated / wall:.1f} simulated s per s); cluster start-up {startup:.1f} s apart",
        f"campaign wall time: {wall:.1f} s for {args.runs} runs; at this rate 1000 runs take {1000 / rate:.0f} s"
        " (target <= 180 s)",
        f"parallel efficiency, campaign / ({args.workers} x single process): {rate / (args.workers * single):.2f}"
        " (target >= 0.8)",
        f"Dask tasks: {tasks}, {run_seconds / tasks:.2f} s of runs each on average (target >= 0.1 s)",
        f"success {summary['successes']}/{summary['runs']}",
    ]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
