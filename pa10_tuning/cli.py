"""Command-line interface: argument parsing and dispatch only; every number comes from a stage module.

``pa10-tune <command> ...`` (or ``python cli.py <command> ...`` from a checkout). Exit codes: 0 success,
1 a negative verdict where a command defines one, 2 bad input (one line on stderr), 141 stdout closed before
the output was written (``| head``; see :func:`main`).
"""

from __future__ import annotations

import argparse
import functools
import math
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from contextlib import redirect_stdout
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn, TextIO

import numpy as np

from .architecture import ARCHITECTURES
from .emulator.errors import EmulatorError
from .errors import InputError, ToolkitError
from .fileio import check_output_file, check_output_folder, output_under
from .names import printable


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _angles(text: str, unit: str = "rad") -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=float)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of angles [{unit}]") from exc
    if unit == "deg" and not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected finite angles [deg]")
    return values


def _angles_deg(text: str) -> np.ndarray:
    """Angles given in degrees (as in task files), returned in radians."""
    return np.deg2rad(_angles(text, "deg"))


def _displacement(text: str) -> dict[str, float]:
    moves: dict[str, float] = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        try:
            moves[key.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not np.isfinite(moves.get(key.strip(), np.nan)):
            raise argparse.ArgumentTypeError(f"{item!r}: expected coordinate=value, e.g. y=0.2 [m] or alpha=0.26 [rad]")
    return moves


def _architectures(text: str) -> tuple[str, ...]:
    """``pi,scheduled`` → ``("pi", "scheduled")``, each one of the architectures (else one line naming the option)."""
    names = tuple(item.strip() for item in text.split(","))
    if not names or any(name not in ARCHITECTURES for name in names) or len(set(names)) != len(names):
        raise InputError("--architectures", text, "comma-separated, distinct names among " + ", ".join(ARCHITECTURES))
    return names


def _margin_front(text: str | None) -> list[tuple[float, float]]:
    """``1.5:20,2:30`` → ``[(1.5, 20.0), (2.0, 30.0)]``: gain margins > 1, phase margins in [0, 90) deg (else one
    line naming ``--margin-front``)."""
    if text is None:
        return []
    pairs = []
    expected = "comma-separated gain margin:phase margin [deg] pairs, a gain margin > 1 and a phase margin in [0, 90)"
    for item in text.split(","):
        try:
            gain, phase = (float(v) for v in item.split(":"))
        except ValueError:
            raise InputError("--margin-front", text, expected + ", e.g. 1.5:20,2:30,2.5:40") from None
        if not (math.isfinite(gain) and gain > 1 and 0 <= phase < 90):
            raise InputError("--margin-front", text, expected)
        pairs.append((gain, phase))
    return pairs


def _add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default="pa10_7ce", help="shipped robot name or path to a URDF/robot folder")
    parser.add_argument(
        "--tip-frame", default=None, help="end-effector frame (default: the sidecar's or the URDF's last)"
    )


def _add_engine_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--engine", choices=("fast", "reference"), default="fast",
        help="drives and plant between frames: fast (compiled, default) or reference (Python)",
    )  # fmt: skip


#: pa10_tuning.simulation.engines.ENGINES and DEFAULT_ENGINE (a test checks), spelled out so that building the
#: parser does not import the simulator (casadi, Pinocchio: seconds).
SIMULATION_ENGINES, DEFAULT_SIMULATION_ENGINE = ("compiled", "fast", "reference"), "compiled"


def _add_simulation_engine_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--engine", choices=SIMULATION_ENGINES, default=DEFAULT_SIMULATION_ENGINE,
        help="compiled (the whole loop in one native call, default), fast (compiled drives and plant between"
        " Python frames) or reference (all Python, the oracle)",
    )  # fmt: skip


def _add_cluster_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--workers", type=int, default=None,
        help=f"worker processes of the local Dask cluster for {what} (default: one per core; 1: in this process; the "
        "numbers do not depend on it)",
    )  # fmt: skip
    parser.add_argument(
        "--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:port) to use instead"
    )


#: What ``pa10-tune --help`` opens with: what the program does for its user.
DESCRIPTION = (
    "Choose, certify and validate the gains of the two-loop operational-space controller of an industrial arm "
    "(resolved-motion-rate control outside, a joint-velocity PI inside; Campa et al. 2010), by default the "
    "Mitsubishi PA10-7CE. 'pa10-tune run' does everything and ends by naming the gain file to load and why; the "
    "other commands run one stage each."
)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pa10-tune", description=DESCRIPTION)
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pa10-tune {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    bounds = commands.add_parser("bounds", help="bound the model constants over the configuration domain")
    _add_robot_arguments(bounds)
    bounds.add_argument("--samples", type=int, default=100_000, help="random configurations (default 100000)")
    bounds.add_argument("--seed", type=int, default=0, help="seed of the sampler (default 0)")
    bounds.add_argument("--s-min", type=float, default=0.1, help="smallest admissible sigma_min(J) (default 0.1)")
    bounds.add_argument("--c-min", type=float, default=0.5, help="smallest admissible |cos beta| (default 0.5)")
    bounds.add_argument("--joint-speed-bound", type=float, default=None, help="V̄ [rad/s] for k_dJp (default |q̇_max|)")
    bounds.add_argument("--safety-factor", type=float, default=1.1, help="sup x factor, inf / factor (default 1.1)")
    bounds.add_argument("--operating-limits", action="store_true", help="use the sidecar's operating limits as box")
    bounds.add_argument("--q-lower", type=_angles, default=None, help="user box, lower corner [rad], comma-separated")
    bounds.add_argument("--q-upper", type=_angles, default=None, help="user box, upper corner [rad], comma-separated")
    bounds.add_argument("--workers", type=int, default=None, help="processes (default: all CPUs)")
    bounds.add_argument("--batch-size", type=int, default=2048, help="configurations per batch (default 2048)")
    bounds.add_argument("--refine-starts", type=int, default=4, help="local searches per constant (default 4)")
    bounds.add_argument("--out", type=Path, default=None, help="output JSON (default reports/<robot>/bounds.json)")
    bounds.set_defaults(handler=_run_bounds)

    certify = commands.add_parser("certify", help="assess a gain set with Proposition 1 (exit 0 certified, 1 not)")
    certify.add_argument("--bounds", required=True, help="bounds JSON written by 'bounds'")
    certify.add_argument("--gains", required=True, help="gain file (YAML/JSON) or shipped set name")
    certify.add_argument("--task", required=True, help="task file (YAML) or shipped task name")
    certify.add_argument("--mode", choices=("rigorous", "paper"), default="rigorous", help="default rigorous")
    certify.add_argument("--theta", type=float, default=None, help="fixed θ in (0, 1) (default: searched)")
    certify.add_argument("--json", type=Path, default=None, help="write the certificate as JSON")
    certify.set_defaults(handler=_run_certify)

    verify = commands.add_parser(
        "verify", help="frozen-configuration sampled-data certificate of a gain set (exit 0 certified, 1 not)"
    )
    verify.add_argument("--gains", required=True, help="gain file or shipped set name")
    verify.add_argument("--task", required=True, help="task file or shipped task name")
    verify.add_argument("--bounds", required=True, help="bounds JSON written by 'bounds' (its domain D_q is sampled)")
    verify.add_argument("--case", choices=("A", "B"), default=None, help="default: from the gains' location")
    verify.add_argument("--configurations", type=int, default=500, help="configurations sampled in D_q (default 500)")
    verify.add_argument("--task-configurations", type=int, default=100, help="along the task's path (default 100)")
    verify.add_argument("--rho-max", type=float, default=None, help="required spectral radius per RMRC period")
    verify.add_argument("--gain-margin", type=float, default=2.0, help="required gain margin (default 2)")
    verify.add_argument("--phase-margin-deg", type=float, default=30.0, help="required phase margin (default 30)")
    verify.add_argument(
        "--require-disk-margin", type=float, default=None, metavar="ALPHA",
        help="also require the disk margin α (all joints of a breaking point at once) at every configuration",
    )  # fmt: skip
    verify.add_argument("--seed", type=int, default=0, help="seed of the domain sampling (default 0)")
    verify.add_argument(
        "--arms", choices=("nominal", "all"), default="nominal",
        help="nominal (the model's arm, default) or all: also masses and inertias x0.8 and x1.2 and a 2 kg flange "
        "payload, the arms the report's 'certified on every arm' covers",
    )  # fmt: skip
    _add_cluster_arguments(verify, "the arms (with --arms all)")
    verify.add_argument("--json", type=Path, default=None, help="write the certificate as JSON")
    verify.set_defaults(handler=_run_verify)

    tune = commands.add_parser("tune", help="choose gains by optimisation and write gain files (exit 1: none)")
    tune.add_argument("--bounds", required=True, help="bounds JSON written by 'bounds'")
    tune.add_argument("--task", required=True, help="task file (YAML) or shipped task name")
    tune.add_argument(
        "--objective", choices=("tracking", "ultimate-bound", "gamma"), default=None,
        help="tracking (default: the best simulated tracking, on the arm's emulated cabinet, under the "
        "frozen-configuration certificate), or Proposition 1's ultimate bound or γ",
    )  # fmt: skip
    tune.add_argument("--case", choices=("A", "B"), default="A", help="tracking: A torque mode, B velocity mode")
    tune.add_argument("--evaluations", type=int, default=60, help="tracking: candidates the simplex may try (60)")
    tune.add_argument(
        "--refinement-rounds", type=int, default=12,
        help="tracking: constraint-generation rounds, each screening the best candidate at every verification "
        "configuration of every arm, adding the worst where it falls short and searching again with a third of "
        "--evaluations (12)",
    )  # fmt: skip
    tune.add_argument(
        "--refinement-configurations", type=int, default=16,
        help="tracking: the most configurations a round adds to each arm's constraints (16)",
    )  # fmt: skip
    tune.add_argument(
        "--parametrisation", choices=("shared", "per-joint"), default="shared",
        help="tracking, case A: shared (two inner bandwidths and one integral ratio, the chapter's structure: 5 "
        "parameters with K) or per-joint (a bandwidth and an integral ratio per joint: 16) (shared)",
    )  # fmt: skip
    tune.add_argument(
        "--architecture", choices=(*ARCHITECTURES, "all"), default="pi",
        help="tracking, case A: the inner loop: pi (the chapter's), pi+gravity (the nominal model's gravity added), "
        "scheduled (gravity and a PI per unit of the nominal joint inertia), or all three side by side, ranked "
        "(docs/theory.md §16) (pi)",
    )  # fmt: skip
    tune.add_argument(
        "--margin-front", default=None, metavar="GM:PM,...",
        help="tracking: also synthesize under each of these margin requirements (gain margin:phase margin [deg], "
        "e.g. 1.5:20,2:30,2.5:40), print what each costs and write margin_front.json beside the gain files",
    )  # fmt: skip
    tune.add_argument(
        "--optimizer", choices=("nelder-mead", "cma"), default="nelder-mead",
        help="tracking: Nelder-Mead (scipy) or CMA-ES (the cma package) (nelder-mead)",
    )  # fmt: skip
    tune.add_argument(
        "--orientation-weight-m", type=float, default=0.1, help="tracking: w of RMS(p̃) + w RMS(φ̃) [m/rad]"
    )
    tune.add_argument("--target-ultimate-bound", type=float, default=None, help="κη̄ target for --objective gamma")
    tune.add_argument("--mode", choices=("rigorous", "paper"), default="rigorous", help="default rigorous")
    tune.add_argument("--period-s", type=float, default=0.01, help="RMRC controller period [s] (default 0.01)")
    tune.add_argument(
        "--inner-period-s",
        type=float,
        default=None,
        help="PI period [s] (default: the sidecar's drives.torque_mode_period_s, else --period-s)",
    )
    tune.add_argument("--gain-margin", type=float, default=2.0, help="required gain margin (default 2)")
    tune.add_argument("--phase-margin-deg", type=float, default=30.0, help="required phase margin (default 30)")
    tune.add_argument(
        "--null-space-gain", type=float, default=None, help="λ of Eq. (55) (default 2.5 with a secondary task)"
    )
    tune.add_argument("--out-dir", type=Path, default=None, help="output folder (default reports/<robot>/gains)")
    tune.add_argument("--write-certified", action="store_true", help="also write the certified, not implementable set")
    tune.add_argument("--json", type=Path, default=None, help="write the synthesis result as JSON")
    _add_cluster_arguments(tune, "the tracking synthesis (its payloads' searches side by side)")
    tune.set_defaults(handler=_run_tune)

    simulate = commands.add_parser("simulate", help="closed-loop simulation against the emulated cabinet")
    simulate.add_argument("--gains", default=None, help="gain file or shipped set name (required without --campaign)")
    simulate.add_argument("--task", default=None, help="task file or shipped task name (required without --campaign)")
    simulate.add_argument(
        "--case", choices=("A", "B", "C", "ideal"), default=None, metavar="{A,B,ideal}",
        help="A torque mode, B velocity mode, ideal continuous time (default: from the gains' location)",
    )  # fmt: skip
    simulate.add_argument("--duration-s", type=float, default=None, help="simulated time (default: the task's)")
    simulate.add_argument("--robot", default=None, help="robot (default: the task's)")
    simulate.add_argument("--bounds", default=None, help="bounds JSON: certify the gains and check σ and κη̄")
    simulate.add_argument("--no-friction", action="store_true", help="ignore the robot file's friction")
    simulate.add_argument("--viscous", type=_angles, default=None, help="viscous friction per joint [N m s/rad]")
    simulate.add_argument("--coulomb", type=_angles, default=None, help="Coulomb friction per joint [N m]")
    simulate.add_argument("--offset-deg", type=_angles, default=None, help="start offset from the task's q0 [deg]")
    simulate.add_argument("--out", type=Path, default=None, help="output folder (default reports/<robot>/sim_<case>)")
    simulate.add_argument(
        "--overwrite", action="store_true",
        help="replace a run in --out that was simulated from another gain file (without it, that is refused)",
    )  # fmt: skip
    _add_simulation_engine_argument(simulate)
    simulate.add_argument("--campaign", type=Path, default=None, help="a campaign folder: re-run one of its runs")
    simulate.add_argument("--campaign-row", type=int, default=None, help="the row of the campaign table to re-run")
    simulate.set_defaults(handler=_run_simulate)

    campaign = commands.add_parser("campaign", help="Monte Carlo robustness campaign on Dask (exit 1: a run failed)")
    campaign.add_argument("--gains", required=True, help="gain file or shipped set name")
    campaign.add_argument("--task", required=True, help="task file or shipped task name")
    campaign.add_argument("--uncertainty", required=True, help="uncertainty file or shipped name (pa10_default)")
    campaign.add_argument("--runs", type=int, required=True, help="number of runs")
    campaign.add_argument("--case", choices=("A", "B"), default=None, help="default: from the gains' location")
    campaign.add_argument("--duration-s", type=float, default=None, help="simulated time per run (default: the task's)")
    campaign.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    campaign.add_argument("--chunk-size", type=int, default=10, help="runs per Dask task and per file (default 10)")
    campaign.add_argument("--scheduler", default=None, help="address of a Dask scheduler (default: a local cluster)")
    campaign.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    campaign.add_argument("--robot", default=None, help="robot (default: the task's)")
    campaign.add_argument("--out", type=Path, default=None, help="folder (default reports/<robot>/campaign_<gains>)")
    campaign.add_argument("--resume", action="store_true", help="finish a campaign started in --out")
    _add_simulation_engine_argument(campaign)
    campaign.set_defaults(handler=_run_campaign)

    emulate = commands.add_parser(
        "emulate", help="serve the emulated PA10 cabinet over UDP (loopback unless --allow-remote)"
    )
    emulate.add_argument(
        "--port", type=_udp_port(allow_zero=True), default=50000, help="UDP port 1..65535 (default 50000; 0 picks one)"
    )
    emulate.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback)")
    emulate.add_argument(
        "--allow-remote", action="store_true",
        help="accept a --host that is not loopback: every host that reaches it can command the arm",
    )  # fmt: skip
    emulate.add_argument("--robot", default="pa10_7ce", help="the arm behind the cabinet")
    emulate.add_argument(
        "--task", default=None, help="start the arm at this task's q0 (default: the home configuration)"
    )
    emulate.add_argument("--watchdog-s", type=float, default=None, help="watchdog limit (default 0.030 s)")
    emulate.add_argument(
        "--duration-s", type=_positive_number, default=None, help="serve this long [s] (default: until Ctrl-C)"
    )
    _add_engine_argument(emulate)
    emulate.set_defaults(handler=_run_emulate)

    control = commands.add_parser(
        "control", help="run the runtime controller against a cabinet over UDP (exit 1: stopped or never ran)"
    )
    control.add_argument("--gains", required=True, help="gain file or shipped set name")
    control.add_argument("--task", required=True, help="task file or shipped task name")
    control.add_argument("--port", type=_udp_port(), default=50000, help="cabinet UDP port 1..65535 (default 50000)")
    control.add_argument("--host", default="127.0.0.1", help="cabinet address (default 127.0.0.1)")
    control.add_argument("--case", choices=("A", "B"), default=None, help="default: from the gains")
    control.add_argument(
        "--duration-s", type=_positive_number, default=None, help="session length [s] (default: the task's)"
    )
    control.add_argument("--robot", default=None, help="robot (default: the task's)")
    control.add_argument(
        "--start-tolerance-rad", type=_positive_number, default=0.01,
        help="refuse to start (exit 2) when a joint is farther than this from the task's q0 [rad] (default 0.01)",
    )  # fmt: skip
    control.add_argument(
        "--clear-alarms", action="store_true",
        help="send 'A' for every axis before 'S' (clears a latched alarm, such as an earlier watchdog trip)",
    )  # fmt: skip
    control.add_argument("--out", type=Path, default=None, help="write log.npz and summary.json here")
    control.set_defaults(handler=_run_control)

    run = commands.add_parser("run", help="the whole pipeline: bounds, certify, tune, simulate, gain files, report")
    _add_robot_arguments(run)
    run.add_argument(
        "--task", default=None,
        help="task file or shipped task name (default: paper_line on the PA10, else one written by 'task' for the arm)",
    )  # fmt: skip
    run.add_argument("--out", type=Path, default=None, help="output folder (default reports/<robot>/)")
    run.add_argument("--samples", type=int, default=100_000, help="bounds samples (default 100000)")
    run.add_argument("--seed", type=int, default=0, help="seed of the sampler (default 0)")
    run.add_argument("--duration-s", type=float, default=None, help="simulated time (default: the task's)")
    run.add_argument(
        "--runs", type=int, default=400,
        help="campaign runs, shared equally by the recommended sets (default 400: 100 each when all four are "
        "recommended; 0: none)",
    )  # fmt: skip
    run.add_argument(
        "--architectures", default=",".join(ARCHITECTURES), metavar="A,B,...",
        help="case A's inner loops to tune side by side (default all: " + ",".join(ARCHITECTURES) + ")",
    )  # fmt: skip
    run.add_argument(
        "--margin-front", default="1.5:20,2.5:40", metavar="GM:PM,...",
        help="margin requirements each case A architecture is also tuned under, besides 2:30 (the report's margin "
        "front; 'none': no front) (default 1.5:20,2.5:40)",
    )  # fmt: skip
    run.add_argument("--uncertainty", default=None, help="campaign uncertainty file (default: <robot>_default)")
    run.add_argument(
        "--workers", type=int, default=None,
        help="processes of the bounds sampling and workers of the run's Dask cluster: the tracking syntheses, the "
        "verifications and the campaign (default: one per core; the numbers do not depend on it)",
    )  # fmt: skip
    run.add_argument(
        "--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:port) for those stages"
    )
    _add_simulation_engine_argument(run)
    run.set_defaults(handler=_run_pipeline)

    task = commands.add_parser("task", help="write a checked cycloid task file for any arm")
    _add_robot_arguments(task)
    task.add_argument(
        "--from-configuration", type=_angles_deg, default=None,
        help="start configuration [deg, comma-separated, as in task files] (default: searched, see README)",
    )  # fmt: skip
    task.add_argument(
        "--displacement", type=_displacement, default=None,
        help="moves as coordinate=value pairs [m or rad], e.g. y=0.2,alpha=0.26 (default y=0.2 and alpha=15 deg)",
    )  # fmt: skip
    task.add_argument("--duration-s", type=float, default=20.0, help="duration of the cycloid [s] (default 20)")
    task.add_argument("--name", default=None, help="task name (default <robot>_cycloid)")
    task.add_argument("--seed", type=int, default=0, help="seed of the start-configuration search (default 0)")
    task.add_argument("--out", type=Path, required=True, help="task file to write (YAML)")
    task.set_defaults(handler=_run_task)

    report = commands.add_parser("report", help="re-render the report of a run folder from its saved results")
    report.add_argument("--from", dest="source", type=Path, required=True, help="folder written by 'run'")
    report.add_argument(
        "--campaign", type=Path, action="append", default=[], help="a campaign folder to include (repeatable)"
    )
    report.set_defaults(handler=_run_report)
    for name, command in commands.choices.items():
        command.set_defaults(handler=_as_command(command, command.get_default("handler"), FIELD_FLAGS.get(name, {})))
    return parser


#: Per command, the fields of the options objects whose names differ from the option that sets them.
FIELD_FLAGS: dict[str, dict[str, str]] = {
    "bounds": {"joint_speed_bound_rad_s": "--joint-speed-bound"},
    "verify": {"disk_margin": "--require-disk-margin", "margins": "--gain-margin/--phase-margin-deg"},
    "tune": {"controller_period_s": "--period-s", "margins": "--gain-margin/--phase-margin-deg"},
    "simulate": {"viscous_Nm_s_per_rad": "--viscous", "coulomb_Nm": "--coulomb", "initial_offset_rad": "--offset-deg"},
    "run": {"out_dir": "--out", "campaign_runs": "--runs"},
}


class _PrintableText:
    """A text stream that drops control characters (an escape sequence in a name from a file never reaches the
    terminal); newlines and tabs pass."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        self._stream.write(printable(text))
        return len(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _as_command(
    parser: argparse.ArgumentParser, handler: Callable[[argparse.Namespace], int], aliases: Mapping[str, str]
) -> Callable[[argparse.Namespace], int]:
    """``handler`` whose output is printable text and whose errors name the options the user typed.

    The stage modules' options objects name their own fields (``duration_s``); an error about one of them is
    raised again naming the command-line option (``--duration-s``). Only options with a type or choices are
    mapped (not paths: a ``robot`` or ``task`` field may come from a file, not from the option).
    """
    flags = {
        action.dest: action.option_strings[-1]
        for action in parser._actions
        if action.option_strings and (action.type is not None or action.choices is not None)
    }
    flags.update(aliases)

    @functools.wraps(handler)
    def run(args: argparse.Namespace) -> int:
        try:
            with redirect_stdout(_PrintableText(sys.stdout)):  # type: ignore[type-var]
                return handler(args)
        except InputError as exc:
            if exc.field not in flags:
                raise
            raise type(exc)(flags[exc.field], exc.value, exc.expected) from exc

    return run


def _output_file(path: Path | None, option: str) -> None:
    """Refuse an unusable output file before any work (see :func:`~pa10_tuning.fileio.check_output_file`)."""
    if path is not None:
        check_output_file(path, option)


def _run_bounds(args: argparse.Namespace) -> int:
    from .bounds import ConfigurationDomain, SamplingOptions, compute_model_bounds, format_bounds_table
    from .robot import load_robot

    robot = load_robot(args.robot, tip_frame=args.tip_frame)
    out = args.out if args.out is not None else output_under("reports", robot.name, "bounds.json")
    check_output_file(out, "--out")
    if (args.q_lower is None) != (args.q_upper is None):
        raise InputError("--q-lower/--q-upper", "only one given", "both corners of the user box, or neither")
    box = None if args.q_lower is None else (args.q_lower, args.q_upper)
    domain = ConfigurationDomain.for_robot(
        robot,
        s_min=args.s_min,
        c_min=args.c_min,
        joint_speed_bound_rad_s=args.joint_speed_bound,
        box=box,
        operating_limits=args.operating_limits,
    )
    options = SamplingOptions(
        samples=args.samples,
        seed=args.seed,
        batch_size=args.batch_size,
        workers=args.workers,
        refine_starts=args.refine_starts,
        safety_factor=args.safety_factor,
    )
    result = compute_model_bounds(robot, domain, options)
    result.save(out)
    print(format_bounds_table(result))
    print(f"wrote {out}")
    return 0


def _run_certify(args: argparse.Namespace) -> int:
    from .certificates.proposition1 import CertificateOptions, certify_files, format_certificate
    from .fileio import write_json_atomic

    _output_file(args.json, "--json")
    options = CertificateOptions(mode=args.mode, theta=args.theta)
    certificate = certify_files(args.bounds, args.gains, args.task, options)
    print(format_certificate(certificate))
    if args.json is not None:
        write_json_atomic(args.json, certificate.to_json())
        print(f"wrote {args.json}")
    return 0 if certificate.certified else 1


def _run_verify(args: argparse.Namespace) -> int:
    from .bounds import ModelBounds
    from .certificates.linear import VerifyOptions, format_linear_certificate, verify
    from .certificates.proposition1 import check_same_robot, robot_of_bounds
    from .fileio import write_json_atomic
    from .gains import load_gains
    from .sampled_data import MarginRequirement
    from .task import load_task

    _output_file(args.json, "--json")
    bounds = ModelBounds.load(args.bounds)
    gains, task = load_gains(args.gains), load_task(args.task)
    robot = check_same_robot(bounds, task.robot, "the task", task.source, task.fits)
    robot = check_same_robot(bounds, gains.robot, "the gains", gains.source, gains.fits) or robot
    robot = robot or robot_of_bounds(bounds)
    if robot is None:
        raise InputError("--bounds", args.bounds, "a bounds file whose robot files are still where it says")
    from .taskfit import check_fits

    check_fits(robot, task, gains, s_min=bounds.domain.s_min, c_min=bounds.domain.c_min)
    options = VerifyOptions(
        case=_default_case(gains, args.case),  # type: ignore[arg-type]
        configurations=args.configurations, task_configurations=args.task_configurations, seed=args.seed,
        margins=MarginRequirement(args.gain_margin, args.phase_margin_deg), rho_max=args.rho_max,
        disk_margin=args.require_disk_margin,
    )  # fmt: skip
    if args.arms == "nominal":
        certificate = verify(robot, gains, task, bounds.domain, options)
        print(format_linear_certificate(certificate))
        if args.json is not None:
            write_json_atomic(args.json, certificate.to_json())
            print(f"wrote {args.json}")
        return 0 if certificate.certified else 1
    from .certificates.linear import verify_arms
    from .cluster import describe_executor, executor_for
    from .tracking import every_arm

    arms = every_arm(robot)
    with executor_for(args.workers, args.scheduler) as executor:
        print(f"verifying on {len(arms)} arms on {describe_executor(executor)}", flush=True)
        verdicts = verify_arms(arms, gains, task, bounds.domain, options, executor=executor)
    for name, arm_certificate in verdicts.certificates.items():
        print(f"--- {name} arm ---")
        print(format_linear_certificate(arm_certificate))
    every = (
        "CERTIFIED on every arm"
        if verdicts.certified
        else "NOT certified on every arm: " + ", ".join(verdicts.failing())
    )
    print(f"{every} ({', '.join(verdicts.certificates)})")
    if args.json is not None:
        document = verdicts.to_json() | {"certificates": {n: c.to_json() for n, c in verdicts.certificates.items()}}
        write_json_atomic(args.json, document)
        print(f"wrote {args.json}")
    return 0 if verdicts.certified else 1


def _gain_folder(path: Path, json_path: Path | None) -> Path:
    """Refuse an unusable gain-file folder (and a ``--json`` at the same path) before any work."""
    from .gainfiles import GAIN_FILES

    check_output_folder(path, "--out-dir", GAIN_FILES)
    if json_path is not None and json_path.resolve() == path.resolve():
        raise InputError("--json", str(json_path), "a file path other than the --out-dir folder")
    return path


def _run_tune(args: argparse.Namespace) -> int:
    from .bounds import ModelBounds

    _output_file(args.json, "--json")
    if args.out_dir is not None:
        _gain_folder(args.out_dir, args.json)
    if args.architecture != "pi" and args.case != "A":  # before any file is read
        raise InputError("--architecture", args.architecture, "pi with --case B (the drives' PI has no model)")
    if args.architecture != "pi" and args.objective not in (None, "tracking"):
        raise InputError("--architecture", args.architecture,
                         f"pi with --objective {args.objective} (Proposition 1's synthesis tunes the chapter's PI; the "
                         "other inner loops are tuned by --objective tracking)")  # fmt: skip
    bounds = ModelBounds.load(args.bounds)
    if args.objective is None:  # tracking, scored on the arm's emulated cabinet
        args.objective = "tracking"
    if args.objective == "tracking":
        return _run_tune_tracking(args, bounds)
    from .certificates.per_axis import MarginRequirement
    from .certificates.proposition1 import check_same_robot
    from .fileio import write_json_atomic
    from .gainfiles import write_gain_files
    from .synthesis import SynthesisOptions, format_synthesis, synthesize
    from .task import load_task

    options = SynthesisOptions(
        objective=args.objective,
        target_ultimate_bound=args.target_ultimate_bound,
        mode=args.mode,
        controller_period_s=args.period_s,
        inner_period_s=args.inner_period_s,
        margins=MarginRequirement(args.gain_margin, args.phase_margin_deg),
        null_space_gain=args.null_space_gain,
    )
    out_dir = args.out_dir if args.out_dir is not None else output_under("reports", bounds.robot["name"], "gains")
    _gain_folder(out_dir, args.json)
    task = load_task(args.task)
    check_same_robot(bounds, task.robot, "the task", task.source, task.fits)
    result = synthesize(bounds, task, options)
    print(format_synthesis(result))
    written = write_gain_files(result, bounds, task, out_dir, args.bounds, args.write_certified)
    if args.json is not None:
        written.append(write_json_atomic(args.json, result.to_json()))
    for path in written:
        print(f"wrote {path}")
    return 0 if result.recommended is not None else 1


def _run_tune_tracking(args: argparse.Namespace, bounds: Any) -> int:
    from .certificates.proposition1 import check_same_robot, robot_of_bounds
    from .fileio import write_json_atomic
    from .sampled_data import MarginRequirement
    from .task import load_task
    from .tracking import TrackingOptions, format_ranking, format_tracking
    from .tracking.synthesis import synthesize_cases

    architectures = ARCHITECTURES if args.architecture == "all" else (args.architecture,)
    if args.margin_front is not None and len(architectures) > 1:
        raise InputError("--margin-front", args.margin_front, "one --architecture at a time (not all)")
    if len(architectures) > 1 and args.json is not None:
        raise InputError("--json", str(args.json), "one --architecture at a time (not all): each has its folder")
    base = TrackingOptions(
        case=args.case, orientation_weight_m=args.orientation_weight_m,
        margins=MarginRequirement(args.gain_margin, args.phase_margin_deg), evaluations=args.evaluations,
        refinement_rounds=args.refinement_rounds,
        refinement_configurations=args.refinement_configurations,
        parametrisation=args.parametrisation, optimizer=args.optimizer,
        null_space_gain=2.5 if args.null_space_gain is None else args.null_space_gain,
        controller_period_s=args.period_s, inner_period_s=args.inner_period_s,
    )  # fmt: skip
    all_options = [replace(base, architecture=a) for a in architectures]
    front_requirements = _margin_front(args.margin_front)
    folders = {}
    for options in all_options:  # with several architectures, --out-dir holds one folder per set
        default = output_under("reports", bounds.robot["name"], "gains", options.name)
        chosen = (
            default if args.out_dir is None else args.out_dir / options.name if len(all_options) > 1 else args.out_dir
        )
        folders[options.key] = _gain_folder(chosen, args.json)
    out_dir = folders[all_options[0].key]
    if front_requirements:
        check_output_folder(out_dir, "--out-dir", ("margin_front.json",))
    task = load_task(args.task)
    robot = check_same_robot(bounds, task.robot, "the task", task.source, task.fits) or robot_of_bounds(bounds)
    if robot is None:
        raise InputError("--bounds", args.bounds, "a bounds file whose robot files are still where it says")
    from .taskfit import check_fits

    check_fits(robot, task, s_min=bounds.domain.s_min, c_min=bounds.domain.c_min)
    from .drive_model import arm_drives

    drives = arm_drives(robot)
    if args.case == "A" and args.inner_period_s is None:  # the arm's torque frames (its sidecar's), as run tunes it
        if drives.torque_mode_period_s is not None:
            all_options = [replace(options, inner_period_s=drives.torque_mode_period_s) for options in all_options]
    for options in all_options:  # before any work: the periods in whole ticks of this arm's drives
        options.for_arm(drives.settings.velocity_period_s)
    from .cluster import describe_executor, executor_for

    with executor_for(args.workers, args.scheduler) as executor:
        labels = ", ".join(options.label for options in all_options)
        print(f"tracking synthesis of {labels} on {describe_executor(executor)}", flush=True)
        results = synthesize_cases(robot, bounds, task, all_options, executor, print, bar=True)
        result = results[0]
        front = None
        if front_requirements:
            from .tracking.synthesis import FrontPoint, margin_front

            here = FrontPoint(args.gain_margin, args.phase_margin_deg, result)
            front = margin_front(robot, bounds, task, all_options[0], front_requirements, executor, print,
                                 known=[here])  # fmt: skip
    written: list[Path] = []
    for each in results:
        print(format_tracking(each))
        written += _write_tracking_result(each, bounds, task, robot, folders[each.options.key], args)
    if len(results) > 1:
        print(format_ranking(results))
    if front is not None:
        from .tracking.synthesis import format_front

        print(format_front(front))
        written.append(write_json_atomic(out_dir / "margin_front.json", {
            "schema": "pa10_tuning.margin_front", "case": args.case, "parametrisation": args.parametrisation,
            "architecture": all_options[0].architecture, "points": [point.to_json() for point in front],
        }))  # fmt: skip
    if args.json is not None:
        written.append(write_json_atomic(args.json, result.to_json()))
    for path in written:
        print(f"wrote {path}")
    return 0 if any(each.recommended is not None for each in results) else 1


def _write_tracking_result(
    result: Any, bounds: Any, task: Any, robot: Any, out_dir: Path, args: argparse.Namespace
) -> list[Path]:
    """The gain files of one synthesis' recommended set, with Proposition 1's verdicts in both modes."""
    from .certificates.proposition1 import CertificateOptions, certify
    from .gainfiles import write_tracking_gain_files

    if result.recommended is None:
        return []
    gains = result.recommended.gains
    proposition1 = {}
    for mode in ("rigorous", "paper"):
        c = certify(bounds, task, gains, CertificateOptions(mode=mode), robot)
        proposition1[mode] = {"certified": c.certified, "verdict": c.verdict, "gamma_gap": c.gap}
    return write_tracking_gain_files(result, bounds, task, out_dir, args.bounds, proposition1)


def _default_case(gains: object, case: str | None) -> str:
    if case is not None:
        return case
    return "A" if getattr(gains, "location", "controller") == "controller" else "B"


def _run_simulate(args: argparse.Namespace) -> int:
    from .certificates.proposition1 import CertificateOptions, certify_files
    from .gains import load_gains
    from .robot import load_robot
    from .simulation import RUN_FILES, SimulationOptions, format_summary, simulate
    from .task import load_task
    from .taskfit import check_fits

    if args.campaign is not None or args.campaign_row is not None:
        return _rerun_campaign_row(args)
    for name, value in (("--gains", args.gains), ("--task", args.task)):
        if value is None:
            raise InputError(name, None, "a gain file and a task file (or --campaign DIR --campaign-row K)")
    gains, task = load_gains(args.gains), load_task(args.task)
    robot = load_robot(args.robot or task.robot or "pa10_7ce")
    check_fits(robot, task, gains)
    case = _default_case(gains, args.case)
    out = args.out if args.out is not None else output_under("reports", robot.name, f"sim_{case}")
    check_output_folder(out, "--out", RUN_FILES)
    gains.check_dimensions(robot.n_joints, robot.task_dim)
    n = robot.n_joints
    for name, values in (("--viscous", args.viscous), ("--coulomb", args.coulomb), ("--offset-deg", args.offset_deg)):
        if values is not None and values.shape != (n,):
            raise InputError(name, values.tolist(), f"{n} comma-separated numbers, one per joint")
    options = SimulationOptions(
        case=case,  # type: ignore[arg-type]
        duration_s=args.duration_s,
        friction=not args.no_friction,
        viscous_Nm_s_per_rad=None if args.viscous is None else tuple(args.viscous),
        coulomb_Nm=None if args.coulomb is None else tuple(args.coulomb),
        initial_offset_rad=None if args.offset_deg is None else tuple(np.deg2rad(args.offset_deg)),
        engine=args.engine,
    )
    replaced = _earlier_run(out, gains, args.overwrite)
    certificate = None
    if args.bounds is not None:
        _same_model(args.bounds, robot)
        certificate = certify_files(args.bounds, args.gains, args.task, CertificateOptions())
    result = simulate(robot, gains, task, options, certificate)
    print(format_summary(result))
    if replaced:
        print(replaced)
    for path in result.save(out):
        print(f"wrote {path}")
    return 0 if not result.failed else 1


def _same_model(bounds_path: str, robot: Any) -> None:
    """Refuse a bounds file of another robot model than the one simulated (its certificate figures would be that
    model's): one line, as ``certify`` and ``tune`` refuse it."""
    from .bounds import ModelBounds

    bounds = ModelBounds.load(bounds_path)
    if bounds.model_hash != robot.model_hash:
        raise InputError(
            "--bounds", bounds_path,
            f"the bounds of the simulated robot '{robot.name}' (model hash {robot.model_hash[:19]}...); this file "
            f"bounds '{bounds.robot.get('name')}' ({bounds.model_hash[:19]}...), another model (--robot chooses the "
            "simulated one)",
        )  # fmt: skip


def _earlier_run(out: Path, gains: Any, overwrite: bool) -> str:
    """What replacing the run already in ``out`` means: refused (without ``overwrite``) when it was simulated from
    another gain file; else the line to print (empty when the folder holds no run)."""
    import json

    try:
        earlier = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        source = earlier["inputs"]["gains"]
    except (OSError, ValueError, KeyError, TypeError):
        return ""
    same = source.get("source") == gains.source and source.get("name") == gains.name
    described = f"gains {source.get('name')!r} ({source.get('source')})"
    if not same and not overwrite:
        raise InputError(
            "--out", str(out),
            f"a folder for runs of {gains.name!r} ({gains.source}): it holds a run of {described}; give another --out, "
            "or --overwrite to replace it",
        )  # fmt: skip
    return f"replaces the earlier run in {out} ({'the same gain file' if same else described})"


def _rerun_campaign_row(args: argparse.Namespace) -> int:
    from .campaign import load_campaign, rerun
    from .simulation import RUN_FILES, format_summary

    if args.campaign is None or args.campaign_row is None:
        raise InputError("--campaign/--campaign-row", "only one given", "both: the campaign folder and a row of it")
    out = args.out if args.out is not None else Path(args.campaign) / f"row_{args.campaign_row}"
    check_output_folder(out, "--out", RUN_FILES)
    inputs, table = load_campaign(args.campaign)
    result = rerun(inputs, table, args.campaign_row, engine=args.engine)
    print(f"campaign {args.campaign}, row {args.campaign_row} (run {int(table['run'][args.campaign_row])}):")
    print(format_summary(result))
    for path in result.save(out):
        print(f"wrote {path}")
    return 0 if not result.failed else 1


def _run_campaign(args: argparse.Namespace) -> int:
    from .campaign import CAMPAIGN_FILES, CAMPAIGN_FOLDERS, CampaignInputs, CampaignSpec, format_campaign, run_campaign
    from .gains import load_gains
    from .robot import load_robot
    from .task import load_task
    from .taskfit import check_fits
    from .uncertainty import load_uncertainty

    gains, task = load_gains(args.gains), load_task(args.task)
    uncertainty = load_uncertainty(args.uncertainty)
    robot = load_robot(args.robot or task.robot or "pa10_7ce")
    check_fits(robot, task, gains)
    uncertainty.check_robot(robot)
    spec = CampaignSpec(
        runs=args.runs, case=_default_case(gains, args.case), duration_s=args.duration_s, seed=args.seed,
        chunk_size=args.chunk_size, engine=args.engine,
    )  # fmt: skip
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "a number of worker processes >= 1")
    inputs = CampaignInputs(robot, gains, task, uncertainty, spec)
    inputs.check()
    out = args.out if args.out is not None else output_under("reports", robot.name, f"campaign_{gains.name}")
    check_output_folder(out, "--out", CAMPAIGN_FILES, CAMPAIGN_FOLDERS)
    summary = run_campaign(inputs, out, resume=args.resume, scheduler=args.scheduler, workers=args.workers)
    print(format_campaign(summary))
    print(f"wrote {out / 'runs.parquet'} and {out / 'summary.json'}")
    return 0 if summary["successes"] == summary["runs"] else 1


def _udp_port(allow_zero: bool = False) -> Callable[[str], int]:
    """An argparse type: a UDP port 1..65535 (0 too when ``allow_zero``: the system picks a free one)."""
    lowest = 0 if allow_zero else 1

    def port(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or not lowest <= value <= 65535:
            raise argparse.ArgumentTypeError(f"{text!r} is not a UDP port: expected a whole number {lowest}..65535")
        return value

    return port


def _positive_number(text: str) -> float:
    """An argparse type: a positive, finite number (a time [s] or a tolerance)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive, finite number")
    return value


def _run_emulate(args: argparse.Namespace) -> int:
    import time

    from .drive_model import arm_drives
    from .emulator import Cabinet, CabinetSettings, UdpCabinetServer, codec_for
    from .emulator.transport import is_loopback_host
    from .robot import load_robot
    from .runtime import HOME_TASK, home_configuration
    from .simulation import RigidBodyPlant, make_engine
    from .task import load_task

    if not is_loopback_host(args.host):
        if not args.allow_remote:
            raise InputError(
                "--host", args.host, "a loopback address (127.0.0.1, the default); any other address lets every host"
                " that reaches it command the arm (no authentication): add --allow-remote to accept that"
            )  # fmt: skip
        print(
            f"pa10-tune emulate: warning: serving on {args.host}, not loopback: any host that can reach this"
            " address can start, move and stop the emulated arm (the cabinet has no authentication)",
            file=sys.stderr,
        )
    robot = load_robot(args.robot)
    drives = arm_drives(robot)
    if args.task:
        q0, where = load_task(args.task).start_configuration_rad, f"task {args.task}'s q0"
    else:
        q0, where = home_configuration(robot), f"the home configuration, q0 of {HOME_TASK}"
    settings = CabinetSettings(
        watchdog_s=args.watchdog_s if args.watchdog_s is not None else CabinetSettings().watchdog_s,
        joint_lower_rad=tuple(robot.lower_limit_rad), joint_upper_rad=tuple(robot.upper_limit_rad),
    )  # fmt: skip
    cabinet = Cabinet(
        RigidBodyPlant(robot, q0), settings, drives.settings, scaling=drives.scaling(),
        engine=make_engine(args.engine, robot.model), codec=codec_for(drives.transport, robot.n_joints),
    )  # fmt: skip
    try:
        server = UdpCabinetServer(cabinet, host=args.host, port=args.port)
    except OSError as exc:
        raise InputError("--port", args.port, f"a free UDP port on {args.host} ({exc})") from exc
    if threading.current_thread() is threading.main_thread():
        # SIGINT stops the emulator even when it was started with SIGINT ignored (a background job of a
        # script, a test runner's worker): Python then installs no KeyboardInterrupt handler of its own
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with server:
        host, port = server.address
        degrees = ", ".join(f"{v:.4g}" for v in np.degrees(q0))
        kind = "PA10 cabinet" if drives.transport == "arcnet-pa10" else f"{robot.n_joints}-axis generic cabinet"
        print(f"serving the emulated {kind} ({robot.name}) on udp://{host}:{port}", flush=True)
        if drives.assumed:
            print("  drives: assumed (derived from the model, docs/drives.md), not measured", flush=True)
        print(f"  arm at q = ({degrees}) deg: {where}", flush=True)
        try:
            if args.duration_s is not None:
                time.sleep(args.duration_s)
            else:
                while True:
                    time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    stats = server.stats_snapshot()
    print(
        f"stopped: {stats.frames_received} frames, {stats.replies_sent} replies, {stats.rejected_total} rejected,"
        f" {stats.watchdog_trips} watchdog trips"
    )
    return 0


def _run_control(args: argparse.Namespace) -> int:
    import time

    from .drive_model import arm_drives
    from .emulator import UdpLink, codec_for
    from .gains import load_gains
    from .robot import load_robot
    from .runtime import StartPoseError, TwoLoopController, run_session
    from .simulation import RUN_FILES, SimulationResult, format_summary, summarise
    from .task import check_duration, load_task
    from .taskfit import check_fits

    if args.duration_s is not None:  # a session is one motion, as a task: at most an hour
        check_duration(args.duration_s, "--duration-s")
    if args.out is not None:
        check_output_folder(args.out, "--out", RUN_FILES)
    gains, task = load_gains(args.gains), load_task(args.task)
    robot = load_robot(args.robot or task.robot or "pa10_7ce")
    check_fits(robot, task, gains)
    case = _default_case(gains, args.case)
    drives = arm_drives(robot)
    codec = codec_for(drives.transport, robot.n_joints)
    controller = TwoLoopController(robot, gains, task, case, scaling=drives.scaling(), codec=codec)  # type: ignore[arg-type]
    duration = args.duration_s if args.duration_s is not None else task.duration_s
    period = controller.period_s
    address = f"udp://{args.host}:{args.port}"
    timeout_s = max(0.05, 2 * period)
    start = time.perf_counter()

    def between(k: int) -> bool:
        delay = start + (k + 1) * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        return delay > 0

    with UdpLink((args.host, args.port), timeout_s=timeout_s, codec=codec) as link:
        try:
            session = run_session(
                controller, link, duration, between,
                clear_alarms=args.clear_alarms, start_tolerance_rad=args.start_tolerance_rad,
            )  # fmt: skip
        except StartPoseError as exc:
            raise InputError(
                exc.field, exc.value, f"{exc.expected} (--start-tolerance-rad; an emulator serves the arm at its"
                " home configuration, or at the q0 of 'emulate --task', when it starts)",
            ) from exc  # fmt: skip
    hint = "" if args.clear_alarms or "cabinet alarm" not in session.ended else " (--clear-alarms clears it)"
    if session.periods == 0:  # nothing was controlled: a reason, no summary of an empty run, no files
        why = ""
        if not session.started and link.refusals:
            why = f": nothing listens at {address} (connection refused)"
        elif not session.started:
            why = (
                f": no reply from {address} within {timeout_s:g} s (no cabinet there, or one that another"
                " controller holds until its 'E' or a watchdog trip)"
            )
        print(f"pa10-tune control: not run: {session.ended}{why}{hint}", file=sys.stderr)
        return 1
    log = session.arrays(robot.n_joints, robot.task_dim)
    extra = {"transport": address, "periods": session.periods, "overruns": session.overruns,
             "controller_period_s": period, "wall_time_s": time.perf_counter() - start,
             "start_deviation_rad": session.start_deviation_rad}  # fmt: skip
    effort = drives.scaling().effort_limit_Nm  # where the cabinet's drives saturate, as simulate counts it
    result = SimulationResult(
        log, summarise(log, robot, task, case, session.ended, None, extra, effort_limit_Nm=effort)
    )
    print(format_summary(result))
    print(f"  {session.periods} periods at {period:g} s over UDP, {session.overruns} overruns")
    if args.out is not None:
        for path in result.save(args.out):
            print(f"wrote {path}")
    if result.diverged:
        print(f"pa10-tune control: stopped: {session.ended}{hint}", file=sys.stderr)
        return 1
    return 0 if not result.failed else 1  # completed, but saturated, in a limit cycle or beyond a speed limit


def _run_pipeline(args: argparse.Namespace) -> int:
    from .pipeline import PipelineOptions, run_pipeline

    options = PipelineOptions(
        robot=args.robot,
        tip_frame=args.tip_frame,
        task=args.task,
        out_dir=args.out,
        samples=args.samples,
        seed=args.seed,
        duration_s=args.duration_s,
        campaign_runs=args.runs,
        uncertainty=args.uncertainty,
        workers=args.workers,
        scheduler=args.scheduler,
        engine=args.engine,
        architectures=_architectures(args.architectures),
        margin_front=() if args.margin_front == "none" else tuple(_margin_front(args.margin_front)),
    )
    out = run_pipeline(options)
    print(f"report: {out / 'report.html'} and {out / 'report.pdf'}")
    _print_what_to_load(out)
    return 0


def _print_what_to_load(out: Path) -> None:
    """The console's last lines: the gain file to load and one sentence on why (``results.json``'s recommendation,
    the one the report opens with)."""
    from .recommendation import console_lines
    from .report import load_results

    for line in console_lines(load_results(out)["recommendation"], str(out)):
        print(line)


def _run_task(args: argparse.Namespace) -> int:
    import yaml

    from .fileio import write_atomic
    from .robot import load_robot
    from .taskfit import make_task

    robot = load_robot(args.robot, tip_frame=args.tip_frame)
    document, fit = make_task(
        robot, start_configuration_rad=args.from_configuration, displacement=args.displacement,
        duration_s=args.duration_s, name=args.name, seed=args.seed,
    )  # fmt: skip
    header = f"# Written by 'pa10-tune task --robot {robot.spec}'. Schema: pa10_tuning task, version 1 (README).\n"
    write_atomic(args.out, header + yaml.safe_dump(document, sort_keys=False, allow_unicode=True, width=110))
    print(f"task {document['name']} for {robot.name}: {fit.describe()}")
    print(f"wrote {args.out}")
    return 0


def _run_report(args: argparse.Namespace) -> int:
    from .report import render_report

    for path in render_report(args.source, campaigns=args.campaign):
        print(f"wrote {path}")
    return 0


#: Exit code when stdout was closed early (``pa10-tune ... | head``): 128 + SIGPIPE, what a shell reports for a
#: program that a broken pipe ended, so that ``set -o pipefail`` still sees the output was cut short.
BROKEN_PIPE_EXIT = 141


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 success, 1 negative verdict, 2 bad input, 141 stdout closed early).

    When the reader of stdout goes away (a pipe into ``head``), the command stops quietly at its next output:
    no traceback, stdout redirected to the null device, exit code :data:`BROKEN_PIPE_EXIT`.
    """
    try:
        code = _main(argv)
        sys.stdout.flush()  # buffered output to a pipe: a closed reader shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        if not _stdout_closed():
            raise
        _silence_stdout()
        return BROKEN_PIPE_EXIT


def _main(argv: Sequence[str] | None) -> int:
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors (the latter already printed)
        return int(exc.code or 0)
    try:
        return int(args.handler(args))
    except (ToolkitError, EmulatorError) as exc:
        print(f"pa10-tune {args.command}: error: {exc}", file=sys.stderr)
        return 2


def _stdout_closed() -> bool:
    """True when stdout is a pipe or socket whose reader has gone (poll reports an error on it)."""
    import select

    try:
        descriptor = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    if not hasattr(select, "poll"):  # no poll (Windows): a BrokenPipeError there comes from stdout
        return True
    poller = select.poll()
    poller.register(descriptor, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))


def _silence_stdout() -> None:
    """Point stdout at the null device, so that flushing it at exit raises nothing (Python's documented recipe)."""
    import os

    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, sys.stdout.fileno())
    finally:
        os.close(null)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
