"""Monte Carlo robustness campaigns on Dask: many simulations of one gain set on perturbed arms.

A campaign draws, for run i, a :class:`~pa10_tuning.uncertainty.Perturbation` from the uncertainty file with
a random stream seeded by ``(seed, i)`` alone, applies it to the robot (masses, centres of mass, inertias,
payload, friction), and simulates the task with it (sensing noise, period jitter, lost frames, start offset)
through :func:`~pa10_tuning.simulation.simulate`. The result of a run is one row: the drawn parameters, the
RMS and peak errors, the peak torque and saturation share, the frame statistics, how the run ended and
whether it was a success (completed, no saturation, no limit cycle, speeds within limits; see
:mod:`pa10_tuning.simulation.summary`).

Runs are grouped in fixed chunks (the chunking is part of the campaign's identity, not of the cluster). A Dask
task runs one chunk, or several consecutive ones when a chunk is short (:func:`task_groups`: each task carries
at least :data:`TASK_SIMULATED_S_MIN` of simulated time, about 0.1 s of work with the compiled engine against
Dask's millisecond per task, while every worker still gets several tasks). The client writes each chunk's
rows as they arrive, as one Parquet file, atomically (``chunks/chunk_000012.parquet``), so that:

* the same seed gives the same table whatever the number of workers or the order the chunks finish in;
* ``resume`` after a kill (even ``kill -9``) runs only the chunks without a file;
* a remote cluster (``scheduler="tcp://host:port"``) runs the very same code: the robot, gains, task and
  uncertainty travel to the workers as objects, so only ``pa10_tuning`` itself must be installed there.

The summary (:mod:`pa10_tuning.campaign_summary`) gives the success rate with its Clopper–Pearson 95 % interval,
quantiles of the errors, and the worst runs with their parameters; each is re-runnable alone
(``pa10-tune simulate --campaign DIR --campaign-row K``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .campaign_summary import (  # noqa: F401  (the campaign's summary, re-exported)
    WORST_RUNS,
    clopper_pearson,
    failure_reasons,
    format_campaign,
    summarise_campaign,
    worst_runs,
)
from .cluster import LOCAL_WORKER_CONFIG, Cluster, local_cluster  # noqa: F401  (re-exported)
from .drive_model import arm_drives
from .errors import InputError, ToolkitError
from .fileio import is_temporary, jsonable, remove_stale_temporaries, write_atomic, write_json_atomic
from .gains import GainSet
from .robot import Robot, names_robot
from .simulation import SimulationOptions, SimulationResult, check_engine, simulate
from .simulation.engines import DEFAULT_ENGINE
from .task import Task, check_duration
from .uncertainty import Perturbation, UncertaintyModel

CAMPAIGN_SCHEMA = "pa10_tuning.campaign"
CAMPAIGN_SCHEMA_VERSION = 1
#: Default number of runs per chunk (one Parquet file; a Dask task runs one chunk or more, :func:`task_groups`).
DEFAULT_CHUNK_SIZE = 10
#: What a campaign folder receives: files, and folders (the chunks; the worst run's log).
CAMPAIGN_FILES = ("campaign.json", "runs.parquet", "summary.json")
CAMPAIGN_FOLDERS = ("chunks", "worst")


class CampaignError(ToolkitError):
    """A campaign folder cannot be used (another campaign's files, a damaged chunk)."""


@dataclass(frozen=True)
class CampaignSpec:
    """What defines a campaign's table (the same spec gives the same table).

    Attributes:
        runs: Number of runs N.
        case: ``A`` (torque mode) or ``B`` (velocity mode).
        duration_s: Simulated time per run [s]; None for the task's duration.
        seed: Campaign seed; run i draws from ``numpy.random.SeedSequence([seed, i])``.
        chunk_size: Runs per chunk.
        engine: Simulation engine (``compiled``, the default, ``fast`` or ``reference``); it does not change
            the numbers (to round-off: the compiled twin gives the reference's wire counts).
    """

    runs: int
    case: str = "B"
    duration_s: float | None = None
    seed: int = 0
    chunk_size: int = DEFAULT_CHUNK_SIZE
    engine: str = DEFAULT_ENGINE

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise InputError("runs", self.runs, "a whole number of runs >= 1")
        if self.case not in ("A", "B"):
            raise InputError("case", self.case, "A (torque mode) or B (velocity mode)")
        if self.duration_s is not None:
            check_duration(self.duration_s, "duration_s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError("seed", self.seed, "a whole number >= 0")
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, int) or self.chunk_size < 1:
            raise InputError("chunk_size", self.chunk_size, "a whole number of runs per chunk >= 1")
        check_engine(self.engine)

    @property
    def chunks(self) -> list[tuple[int, range]]:
        """``(chunk index, run indices)`` for every chunk."""
        return [
            (k, range(start, min(start + self.chunk_size, self.runs)))
            for k, start in enumerate(range(0, self.runs, self.chunk_size))
        ]


@dataclass(frozen=True, eq=False)
class CampaignInputs:
    """Everything a worker needs, shipped to it once."""

    robot: Robot
    gains: GainSet
    task: Task
    uncertainty: UncertaintyModel
    spec: CampaignSpec

    def check(self) -> None:
        """Refuse, before any work, what would fail every run: a robot whose drives cannot be built, gains or an
        uncertainty file for another robot, torque mode without PI gains, a perturbation that cannot apply.

        Raises:
            InputError: naming the offending input.
        """
        robot = self.robot
        arm_drives(robot)  # drives the cabinet can run (a bad sidecar drives block fails here, before any run)
        self.uncertainty.check_robot(robot)
        self.gains.check_dimensions(robot.n_joints, robot.task_dim)
        for what, name in (("gains", getattr(self.gains, "robot", None)), ("task", self.task.robot)):
            if name and not names_robot(name, robot):
                raise InputError(f"{what}.robot", name, f"the campaign's robot '{robot.name}'")
        if self.spec.case == "A" and not self.gains.inner_gains_known:
            raise InputError("case", "A", "known PI gains for torque mode (the gain file has none): use case B")
        run_perturbation(self, 0).apply(robot)  # the first draw applies (ranges checked against the model)


def run_perturbation(inputs: CampaignInputs, index: int) -> Perturbation:
    """The perturbation of run ``index``: drawn from ``SeedSequence([seed, index])`` alone."""
    rng = np.random.default_rng(np.random.SeedSequence([inputs.spec.seed, index]))
    return inputs.uncertainty.sample(rng, inputs.robot)


def simulation_options(spec: CampaignSpec, perturbation: Perturbation, log_every: int = 1) -> SimulationOptions:
    """The simulation options of a run: the spec's case, duration and engine, the perturbation's disturbances."""
    return SimulationOptions(
        case=spec.case,  # type: ignore[arg-type]
        duration_s=spec.duration_s,
        friction=True,
        viscous_Nm_s_per_rad=tuple(float(v) for v in perturbation.viscous_Nm_s_per_rad),
        coulomb_Nm=tuple(float(v) for v in perturbation.coulomb_Nm),
        initial_offset_rad=tuple(float(v) for v in perturbation.start_offset_rad),
        angle_quantum_rad=perturbation.angle_quantum_rad,
        velocity_noise_rad_s=perturbation.velocity_noise_rad_s,
        period_jitter_s=perturbation.period_jitter_s,
        lost_frame_probability=perturbation.lost_frame_probability,
        noise_seed=perturbation.noise_seed,
        engine=spec.engine,
        log_every=log_every,
    )


def simulate_perturbed(inputs: CampaignInputs, perturbation: Perturbation) -> SimulationResult:
    """Simulate the task on the perturbed arm; the controller keeps the nominal arm ``inputs.robot`` as its model
    (the kinematics, which the perturbation leaves unchanged, and the ĝ(q), diag(M̂(q)) of a ``pi+gravity`` or
    ``scheduled`` inner loop: the gains were tuned for the nominal arm, and the controller knows no other)."""
    robot = perturbation.apply(inputs.robot)
    options = simulation_options(inputs.spec, perturbation)
    return simulate(robot, inputs.gains, inputs.task, options, model=inputs.robot)


#: Result columns of a run, after the perturbation's, with their Arrow types.
RESULT_COLUMNS: dict[str, str] = {
    "ended": "string",
    "success": "bool",
    "completed": "bool",
    "flags": "string",
    "simulated_s": "float64",
    "rms_position_error_mm": "float64",
    "rms_orientation_error_rad": "float64",
    "peak_position_error_mm": "float64",
    "peak_orientation_error_rad": "float64",
    "peak_position_error_after_settling_mm": "float64",
    "peak_orientation_error_after_settling_rad": "float64",
    "max_z_norm": "float64",
    "peak_torque_share_of_limit": "float64",
    "torque_saturation_share": "float64",
    "limit_cycle": "bool",
    "frames_received": "int64",
    "frames_rejected": "int64",
    "frames_lost": "int64",
    "watchdog_trips": "int64",
    "engine": "string",
    "wall_time_s": "float64",
}


def run_row(inputs: CampaignInputs, index: int) -> dict[str, Any]:
    """One run of the campaign as a table row (never raises for a failing run: the row says how it failed)."""
    perturbation = run_perturbation(inputs, index)
    row: dict[str, Any] = {"run": index, **perturbation.as_row()}
    started = time.perf_counter()
    try:
        summary = simulate_perturbed(inputs, perturbation).summary
    except (ToolkitError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        row.update({name: None for name in RESULT_COLUMNS})
        row.update(ended=f"error: {type(exc).__name__}: {exc}", success=False, completed=False, flags="")
        row["wall_time_s"] = time.perf_counter() - started
        return row
    frames = summary.get("frames", {})
    cycle = summary.get("limit_cycle") or {}
    row.update(
        ended=summary["ended"],
        success=bool(summary["success"]),
        completed=summary["ended"] == "completed",
        flags="; ".join(summary["flags"]),
        simulated_s=summary["simulated_s"],
        rms_position_error_mm=summary["rms_position_error_mm"],
        rms_orientation_error_rad=summary["rms_orientation_error_rad"],
        peak_position_error_mm=1e3 * summary["peak_position_error_m"],
        peak_orientation_error_rad=summary["peak_orientation_error_rad"],
        peak_position_error_after_settling_mm=1e3 * summary["peak_position_error_after_settling_m"],
        peak_orientation_error_after_settling_rad=summary["peak_orientation_error_after_settling_rad"],
        max_z_norm=summary["max_z_norm"],
        peak_torque_share_of_limit=summary["peak_torque_share_of_limit"],
        torque_saturation_share=summary["torque_saturation_share"],
        limit_cycle=bool(cycle.get("detected", False)),
        frames_received=frames.get("frames_received"),
        frames_rejected=frames.get("rejected_total"),
        frames_lost=frames.get("lost"),
        watchdog_trips=frames.get("watchdog_trips"),
        engine=summary.get("engine"),
        wall_time_s=time.perf_counter() - started,
    )
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


def run_chunk(inputs: CampaignInputs, indices: Sequence[int]) -> list[dict[str, Any]]:
    """The rows of the runs ``indices`` (one chunk)."""
    return [run_row(inputs, int(i)) for i in indices]


def run_chunks(
    inputs: CampaignInputs, chunks: Sequence[tuple[int, Sequence[int]]]
) -> list[tuple[int, list[dict[str, Any]]]]:
    """``(chunk index, rows)`` of consecutive chunks (one Dask task)."""
    return [(index, run_chunk(inputs, runs)) for index, runs in chunks]


#: Least simulated time a Dask task carries [s] when the chunks allow: about 0.1 s of work with the compiled
#: engine (≈ 250 simulated s per wall s), a hundred times Dask's overhead per task (≈ 1 ms).
TASK_SIMULATED_S_MIN = 30.0
#: Tasks per worker below which chunks are not grouped (the last tasks must not leave workers idle for long).
TASKS_PER_WORKER_MIN = 4


def task_groups(
    inputs: CampaignInputs, chunks: Sequence[tuple[int, range]], workers: int
) -> list[list[tuple[int, range]]]:
    """The chunks to run, grouped into Dask tasks: consecutive chunks until a task carries
    :data:`TASK_SIMULATED_S_MIN`, but never so few tasks that a worker gets fewer than
    :data:`TASKS_PER_WORKER_MIN` (a chunk is never split: it is the unit of the files and of resume).

    Args:
        inputs: The campaign (its spec's chunk size and duration).
        chunks: ``(chunk index, run indices)`` still to run.
        workers: Workers of the cluster.
    """
    duration = inputs.spec.duration_s or inputs.task.duration_s
    per_chunk_s = inputs.spec.chunk_size * duration
    size = max(1, math.ceil(TASK_SIMULATED_S_MIN / per_chunk_s))
    size = max(1, min(size, len(chunks) // (TASKS_PER_WORKER_MIN * max(1, workers))))
    return [list(chunks[start : start + size]) for start in range(0, len(chunks), size)]


# --- Files -------------------------------------------------------------------------------------------------------


def _schema(columns: Sequence[str]) -> Any:
    import pyarrow as pa

    types = {"string": pa.string(), "bool": pa.bool_(), "float64": pa.float64(), "int64": pa.int64()}
    fields = []
    for name in columns:
        if name in RESULT_COLUMNS:
            kind = types[RESULT_COLUMNS[name]]
        elif name in ("run", "noise_seed"):
            kind = pa.int64()
        else:
            kind = pa.float64()
        fields.append(pa.field(name, kind))
    return pa.schema(fields)


def _columns(inputs: CampaignInputs) -> list[str]:
    return ["run", *inputs.uncertainty.nominal(inputs.robot).as_row(), *RESULT_COLUMNS]


def write_chunk(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> Path:
    """Write one chunk's rows as a Parquet file, atomically."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{c: row.get(c) for c in columns} for row in rows], schema=_schema(columns))
    buffer = io.BytesIO()
    pq.write_table(table, buffer)
    return write_atomic(path, buffer.getvalue())


def read_table(folder: str | Path) -> dict[str, np.ndarray]:
    """The campaign table of a folder (``runs.parquet``, else the chunks), as columns sorted by run."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(folder)
    merged = folder / "runs.parquet"
    if merged.is_file():
        table = pq.read_table(merged)
    else:
        files = sorted((folder / "chunks").glob("chunk_*.parquet"))
        if not files:
            raise CampaignError(f"{folder}: no campaign results (no runs.parquet and no chunks/chunk_*.parquet)")
        table = pa.concat_tables([pq.read_table(f) for f in files])
    table = table.sort_by("run")
    return {name: np.asarray(table.column(name).to_numpy(zero_copy_only=False)) for name in table.column_names}


def _manifest(inputs: CampaignInputs) -> dict[str, Any]:
    from . import __version__

    spec = asdict(inputs.spec)
    identity = {
        "spec": spec,
        "robot": {
            "name": inputs.robot.name,
            "model_hash": inputs.robot.model_hash,
            "tip_frame": inputs.robot.tip_frame,
        },
        # the gains' numbers, not where the file is nor its provenance: a moved or re-derived file is the same campaign
        "gains": {k: v for k, v in inputs.gains.to_dict().items() if k not in ("description", "notes", "provenance")},
        "task": inputs.task.describe() | {"source": None},
        "uncertainty": inputs.uncertainty.to_json() | {"source": None},
    }
    digest = hashlib.sha256(json.dumps(jsonable(identity), sort_keys=True).encode()).hexdigest()[:16]
    return {
        "schema": CAMPAIGN_SCHEMA,
        "schema_version": CAMPAIGN_SCHEMA_VERSION,
        "campaign_id": digest,
        "pa10_tuning": __version__,
        **identity,
        "robot_source": str(inputs.robot.sidecar_path or inputs.robot.urdf_path),
        "gains_source": inputs.gains.source,
        "task_source": inputs.task.source,
        "uncertainty_document": inputs.uncertainty.to_json(),
        "chunks": len(inputs.spec.chunks),
        "determinism": "run i draws from numpy.random.SeedSequence([seed, i]); chunks are fixed by chunk_size",
    }


def _chunk_path(folder: Path, index: int) -> Path:
    return folder / "chunks" / f"chunk_{index:06d}.parquet"


def _finished_chunks(folder: Path, inputs: CampaignInputs) -> set[int]:
    """Chunks with a complete file; stale temporary files of a killed write are removed, never read."""
    import pyarrow.parquet as pq

    remove_stale_temporaries(folder / "chunks")
    done = set()
    for index, runs in inputs.spec.chunks:
        path = _chunk_path(folder, index)
        if not path.is_file():
            continue
        try:
            numbers = pq.read_table(path, columns=["run"]).column("run").to_pylist()
        except (OSError, ValueError) as exc:
            raise CampaignError(f"{path}: a damaged chunk file ({exc}); delete it and resume") from exc
        if numbers != list(runs):
            raise CampaignError(f"{path}: holds runs {numbers[:3]}..., expected {runs.start}..{runs.stop - 1}")
        done.add(index)
    return done


def prepare_folder(folder: Path, inputs: CampaignInputs, resume: bool) -> set[int]:
    """Check or create the campaign folder; the set of chunks already done (only with ``resume``)."""
    manifest = _manifest(inputs)
    path = folder / "campaign.json"
    if path.is_file():
        try:
            existing = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise CampaignError(f"{path}: not a readable campaign manifest ({exc})") from exc
        if existing.get("campaign_id") != manifest["campaign_id"]:
            raise CampaignError(
                f"{folder}: holds another campaign (id {existing.get('campaign_id')}, this one"
                f" {manifest['campaign_id']}): choose another --out"
            )
        if not resume:
            raise CampaignError(f"{folder}: this campaign was started already: add --resume to finish it")
        return _finished_chunks(folder, inputs)
    if (folder / "chunks").is_dir() and any(not is_temporary(p.name) for p in (folder / "chunks").iterdir()):
        raise CampaignError(f"{folder}: has chunk files but no campaign.json: choose another --out")
    write_json_atomic(path, jsonable(manifest))
    return set()


# --- Running -----------------------------------------------------------------------------------------------------


@dataclass
class CampaignProgress:
    """Counts for the progress bar."""

    runs: int = 0
    failures: int = 0
    chunks: int = 0
    started: float = field(default_factory=time.perf_counter)


def run_campaign(
    inputs: CampaignInputs,
    out_dir: str | Path,
    *,
    resume: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    cluster: Cluster | None = None,
) -> dict[str, Any]:
    """Run (or finish) the campaign into ``out_dir`` and return its summary (also written as summary.json).

    Args:
        inputs: Robot, gains, task, uncertainty and spec.
        out_dir: The campaign folder.
        resume: Finish a campaign started in ``out_dir`` (its chunks with a file are not redone).
        scheduler: Address of an existing Dask scheduler; default a local cluster.
        workers: Worker processes of the local cluster (default one per core).
        progress: Show a progress bar (on a terminal).
        cluster: A cluster already running (``pa10-tune run`` shares one among its stages); ``scheduler`` and
            ``workers`` are then not used, and the cluster stays open.
    """
    from dask.distributed import as_completed
    from tqdm import tqdm

    folder = Path(out_dir)
    done = prepare_folder(folder, inputs, resume)
    columns = _columns(inputs)
    todo = [(index, runs) for index, runs in inputs.spec.chunks if index not in done]
    counts = CampaignProgress(runs=sum(len(r) for i, r in inputs.spec.chunks if i in done))
    if done:
        counts.failures = int(np.sum(~read_table(folder)["success"].astype(bool)))
    bar = tqdm(
        total=inputs.spec.runs, initial=counts.runs, unit="run",
        desc=f"campaign {inputs.gains.name} (case {inputs.spec.case})", disable=None if progress else True,
    )  # fmt: skip
    if todo:
        _warm_compiled_engine(inputs)
        own = cluster is None
        cluster = Cluster(workers, scheduler) if cluster is None else cluster
        client = cluster.client
        try:
            shipped = client.scatter(inputs, broadcast=True)
            groups = task_groups(inputs, todo, cluster.workers)
            payloads = [[(index, list(runs)) for index, runs in group] for group in groups]
            futures = [client.submit(run_chunks, shipped, payload, pure=False) for payload in payloads]
            for future in as_completed(futures):
                for index, rows in future.result():
                    write_chunk(_chunk_path(folder, index), rows, columns)
                    counts.runs += len(rows)
                    counts.failures += sum(1 for row in rows if not row["success"])
                    bar.update(len(rows))
                bar.set_postfix(failures=counts.failures)
        finally:
            if own:
                cluster.close()
    bar.close()
    return finish_campaign(folder, inputs)


def _warm_compiled_engine(inputs: CampaignInputs) -> None:
    """Compile (or load) the engine's library once in the client, so local workers find it in the cache (and the
    notice of a fallback is printed once, here)."""
    from .simulation.engines import choose_engine, make_engine

    if inputs.spec.engine == "compiled":
        choose_engine("compiled", inputs.robot)
    elif inputs.spec.engine == "fast":
        make_engine("fast", inputs.robot.model)


def run_campaign_serially(inputs: CampaignInputs, out_dir: str | Path, resume: bool = False) -> dict[str, Any]:
    """The same campaign in this process, without Dask (the single-process baseline of bench_campaign)."""
    folder = Path(out_dir)
    done = prepare_folder(folder, inputs, resume)
    columns = _columns(inputs)
    for index, runs in inputs.spec.chunks:
        if index not in done:
            write_chunk(_chunk_path(folder, index), run_chunk(inputs, list(runs)), columns)
    return finish_campaign(folder, inputs)


def finish_campaign(folder: Path, inputs: CampaignInputs) -> dict[str, Any]:
    """Merge the chunks into ``runs.parquet``, write ``summary.json`` and the worst run's log (``worst/``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    manifest = json.loads((folder / "campaign.json").read_text())
    files = [_chunk_path(folder, index) for index, _ in inputs.spec.chunks]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise CampaignError(f"{folder}: chunks missing ({', '.join(missing[:3])}...): resume the campaign")
    table = pa.concat_tables([pq.read_table(f) for f in files]).sort_by("run")
    import io

    buffer = io.BytesIO()
    pq.write_table(table, buffer)
    write_atomic(folder / "runs.parquet", buffer.getvalue())
    columns = {name: np.asarray(table.column(name).to_numpy(zero_copy_only=False)) for name in table.column_names}
    summary = summarise_campaign(columns, manifest)
    worst = summary["worst_runs"][0]["row"] if summary["worst_runs"] else None
    if worst is not None:
        result = rerun(inputs, columns, worst)
        result.save(folder / "worst")
        summary["worst_run_trace"] = "worst/log.npz"
    write_json_atomic(folder / "summary.json", jsonable(summary))
    return summary


def rerun(
    inputs: CampaignInputs, table: Mapping[str, np.ndarray], row: int, engine: str | None = None
) -> SimulationResult:
    """Simulate row ``row`` of a campaign table again, with its logs (the perturbation from its columns).

    Args:
        engine: The simulation engine (default the campaign's); the numbers are the same to round-off.
    """
    if engine is not None and engine != inputs.spec.engine:
        from dataclasses import replace

        inputs = replace(inputs, spec=replace(inputs.spec, engine=engine))
    n = inputs.robot.n_joints
    if not 0 <= row < table["run"].size:
        raise InputError("campaign-row", row, f"a row of the campaign table, 0..{table['run'].size - 1}")
    values = {name: column[row] for name, column in table.items()}
    perturbation = Perturbation.from_row(values, n)
    expected = run_perturbation(inputs, int(values["run"]))
    if perturbation.noise_seed != expected.noise_seed:
        raise CampaignError(f"row {row}: its noise seed does not match run {values['run']} of this campaign")
    return simulate_perturbed(inputs, perturbation)


def load_campaign(folder: str | Path) -> tuple[CampaignInputs, dict[str, np.ndarray]]:
    """The inputs and the table of a campaign folder, the inputs reloaded from the files the manifest names and
    checked against its identity (the same files must still say the same)."""
    from .gains import load_gains
    from .robot import load_robot
    from .task import load_task
    from .uncertainty import uncertainty_from_dict

    folder = Path(folder)
    path = folder / "campaign.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError("campaign", str(folder), f"a campaign folder with a readable campaign.json ({exc})") from exc
    if manifest.get("schema") != CAMPAIGN_SCHEMA:
        raise InputError("campaign", str(folder), f"a folder written by 'pa10-tune campaign' ({CAMPAIGN_SCHEMA})")
    robot_info = manifest["robot"]
    robot = load_robot(manifest["robot_source"], tip_frame=robot_info.get("tip_frame"))
    spec = CampaignSpec(**manifest["spec"])
    inputs = CampaignInputs(
        robot,
        load_gains(manifest["gains_source"]),
        load_task(manifest["task_source"]),
        uncertainty_from_dict(manifest["uncertainty_document"], source=manifest["uncertainty_document"].get("source")),
        spec,
    )
    if _manifest(inputs)["campaign_id"] != manifest["campaign_id"]:
        raise CampaignError(
            f"{folder}: the robot, gains, task or uncertainty files changed since the campaign ran"
            f" (id {manifest['campaign_id']}): the rows cannot be re-run as they were"
        )
    return inputs, read_table(folder)
