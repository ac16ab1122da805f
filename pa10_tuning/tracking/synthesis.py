"""The tracking synthesis of one or several cases: each payload's problem searched and refined as one piece of
work (:func:`search_payload`), the pieces spread over an executor (:mod:`pa10_tuning.cluster`), and each case's
payload fallback decided in the payloads' order (:func:`decide`).

**Same answer for any number of workers.** A piece depends only on the arm, the bounds, the task and its own
options (its payload); the decision reads the pieces in payload order and stops at the first that settles the
case (certified, or its margins hold on every arm). On several workers the lighter payloads' pieces start before
the heavier ones have settled (a speculation: wall time bought with otherwise idle cores), and are cancelled, their
results never read, once an earlier payload settles the case. On one worker they run one after the other and stop
at the same place, sharing one :class:`~.problem.SimulationMemo`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..bounds import ModelBounds
from ..certificates import linear
from ..cluster import InProcess
from ..drive_model import arm_drives
from ..errors import InputError
from ..robot import Robot
from ..task import Task
from ..wording import plural
from .options import TrackingOptions
from .problem import Candidate, Problem, SimulationMemo, pareto_front
from .refinement import _refine_and_verify, _search
from .result import TrackingResult, _chapter_point, _limit_analysis, _statement, why_not_better


@dataclass(frozen=True, eq=False)
class PayloadSearch:
    """What the search of one payload's problem leaves, with everything the result needs of the problem (computed
    where the piece ran: the problem and its frozen plants stay there).

    Attributes:
        payload_kg: The flange payload of the perturbed arm [kg].
        options: The problem's options (``payload_kg`` set).
        candidates: Every evaluated candidate, in evaluation order; the feasible ones with their uniform gain margin
            in K along the task.
        recommended: The candidate the constraint generation recommends (None: none passed).
        verdicts: Its full verification on every arm.
        refinement: The constraint-generation rounds.
        certified: Recommended and certified on every arm.
        screens_passed: Some candidate passed every arm's screen (a lighter payload would not change the margins).
        feasible: Some candidate met the simplex's constraints.
        limit: Why the payload is out of reach, in words ("" when it is not).
        chapter: The chapter's set of the case on the trade-off (None when nothing is recommended).
        evidence: :func:`~.result.why_not_better` of the recommended set.
        added: The configurations the rounds added to each arm's checks [rad].
        log: The progress lines of the piece.
        seconds: Its wall time [s].
        simulations: Runs simulated (the others came from the memo).
    """

    payload_kg: float
    options: TrackingOptions
    candidates: tuple[Candidate, ...]
    recommended: Candidate | None
    verdicts: linear.ArmVerdicts | None
    refinement: tuple[dict[str, Any], ...]
    certified: bool
    screens_passed: bool
    feasible: bool
    limit: str
    chapter: Candidate | None
    evidence: dict[str, Any] = field(default_factory=dict)
    added: dict[str, list[list[float]]] = field(default_factory=dict)
    log: tuple[str, ...] = ()
    seconds: float = 0.0
    simulations: int = 0

    @property
    def settles(self) -> bool:
        """The case's fallback stops here: certified, or the margins hold on every arm."""
        return self.certified or self.screens_passed


def payloads_of(options: TrackingOptions) -> list[float]:
    """The payloads a case is searched with, heaviest first [kg]: the required one, half of it, none."""
    if options.robust and options.payload_kg > 0:
        return [options.payload_kg, options.payload_kg / 2, 0.0]
    return [0.0]


class GivenUp(Exception):
    """A piece stops at its next candidate: the client cancelled it (an earlier payload settled its case); a
    running Dask task is not stopped by a cancel alone."""


#: The Dask event topic of the pieces' progress (:func:`search_payload` on a worker, :func:`synthesize_cases` here).
TOPIC = "pa10-tuning-tracking"


def budget_of(options: TrackingOptions) -> int:
    """The most candidates one piece can evaluate: the first search and every round's search (twice the round's
    budget when it starts where nothing passes)."""
    return options.evaluations + options.refinement_rounds * 2 * options.refinement_budget


def search_payload(
    robot: Robot, bounds: ModelBounds, task: Task, options: TrackingOptions,
    progress: Callable[[str], None] | None = None, memo: SimulationMemo | None = None,
    on_candidate: Callable[[int], None] | None = None, events: bool = False,
) -> PayloadSearch:  # fmt: skip
    """The simplex search and the constraint generation of one payload (``options.payload_kg``), and what the result
    needs of its problem: the candidates' uniform margins, the chapter's point, the evidence (one piece of work).
    ``progress`` gets its lines and ``on_candidate`` its candidate count as they come; with ``events`` (on a Dask
    worker) both go to the worker's event log under :data:`TOPIC` instead, for the client to show."""
    from scipy.optimize import minimize

    started = time.perf_counter()
    log: list[str] = []
    piece = (options.key, options.payload_kg)
    if events:
        from distributed import get_worker

        worker = get_worker()
        key = worker.get_current_task()

        def on_worker(count: int) -> None:
            task = worker.state.tasks.get(key)
            if task is None or task.state in ("cancelled", "released", "forgotten"):
                raise GivenUp(f"{options.label}, payload {piece[1]:g} kg: given up by the client")
            worker.log_event(TOPIC, {"piece": piece, "candidates": count})

        progress = lambda line: worker.log_event(TOPIC, {"piece": piece, "line": line})  # noqa: E731
        on_candidate = on_worker

    def say(line: str) -> None:
        log.append(line)
        if progress:
            progress(line)

    memo = memo if memo is not None else SimulationMemo()
    runs_before = memo.runs
    problem = Problem(robot, bounds, task, options, memo)
    problem.on_candidate = on_candidate
    payload = options.payload_kg
    _search(problem, minimize, problem.start(), 0.5, options.evaluations, xatol=0.02)
    say(f"{options.label}, payload {payload:g} kg: {plural(len(problem.history), 'candidate')} evaluated in "
        f"{time.perf_counter() - started:.0f} s")  # fmt: skip
    feasible = any(c.feasible for c in problem.history)
    recommended, index, verdicts, refinement, limit = None, None, None, [], ""
    certified = screens_passed = False
    if not feasible:
        best = min(problem.history, key=lambda c: c.violation)
        limit = _limit_analysis(problem, best, payload)
    else:
        outcome = _refine_and_verify(problem, options, minimize, say, started)
        recommended, index, verdicts, refinement = (
            outcome.recommended,
            outcome.index,
            outcome.verdicts,
            outcome.refinement,
        )
        certified, screens_passed = outcome.certified, outcome.screens_passed
        if not (certified or screens_passed):
            last = next((e for e in reversed(refinement) if e.get("short_on")), None)
            detail = "" if last is None else (
                f" (the last one screened, {last['rms_position_mm']:.3g} mm, fell short on the "
                + "; ".join(f"{arm} arm: {', '.join(reasons)}" for arm, reasons in last["short_on"].items()) + ")"
            )  # fmt: skip
            limit = (
                f"Out of reach with a {payload:g} kg payload in {options.label}: in "
                f"{plural(len(refinement), 'round')} of constraint generation, each screening the best candidate at "
                f"every verification configuration of every arm, no candidate kept its margins on all of them{detail}."
            )
    margins = {i: problem.uniform_margin(c.gains) for i, c in enumerate(problem.history) if c.feasible}
    candidates = tuple(dataclasses.replace(c, uniform_K_gain_margin=margins.get(i))
                       for i, c in enumerate(problem.history))  # fmt: skip
    if recommended is not None:
        margin = margins[index] if index in margins else problem.uniform_margin(recommended.gains)
        recommended = dataclasses.replace(recommended, uniform_K_gain_margin=margin)
    chapter = _chapter_point(problem)
    evidence = why_not_better(problem, recommended, verdicts) if recommended is not None and verdicts else {}
    return PayloadSearch(
        payload, options, candidates, recommended, verdicts, tuple(refinement), certified, screens_passed, feasible,
        limit, chapter, evidence, {name: [q.tolist() for q in qs] for name, qs in problem.added.items() if qs},
        tuple(log), time.perf_counter() - started, memo.runs - runs_before,
    )  # fmt: skip


def settled(searches: Sequence[PayloadSearch | None], payload_count: int) -> bool:
    """Whether the pieces known so far (in payload order, None where not known yet) decide the case."""
    for search in searches:
        if search is None:
            return False
        if search.settles:
            return True
    return len(searches) == payload_count


def decide(options: TrackingOptions, searches: Sequence[PayloadSearch], seconds: float) -> TrackingResult:
    """The case's result from its payloads' pieces, read in payload order: the first that settles it stands; when
    none does, the first that recommends a set (not certified), else the last; the payloads passed over are the
    result's limits."""
    limits: list[str] = []
    kept: PayloadSearch | None = None
    for search in searches:
        if not search.feasible:
            limits.append(search.limit)
            continue
        if search.settles:
            kept = search
            break
        limits.append(search.limit)
        if kept is None or (search.recommended is not None and kept.recommended is None):
            kept = search
    if kept is None:  # no payload gave any feasible candidate: the last problem's candidates stand
        kept = searches[-1]
    recommended = kept.recommended
    verdicts = kept.verdicts if recommended is not None else None
    statement = _statement(kept.options, recommended, verdicts, kept.chapter)
    if limits:
        statement = " ".join(limits) + " " + statement
    return TrackingResult(
        options.case, recommended, verdicts, kept.candidates, tuple(pareto_front(kept.candidates)), kept.chapter,
        kept.options, statement, seconds, len(kept.candidates), tuple(limits), kept.refinement, kept.evidence,
        kept.added, sum(s.simulations for s in searches),
    )  # fmt: skip


class _Progress:
    """The pieces' progress lines, as they come, and a bar over their candidates (on a terminal only: tqdm hides it
    elsewhere), its total the most candidates the pieces started can still evaluate, so that its estimate of the
    time left is an upper one."""

    def __init__(self, progress: Callable[[str], None] | None, bar: bool) -> None:
        from threading import Lock

        self.progress, self.lock = progress, Lock()
        self.counts: dict[tuple[str, float], int] = {}
        self.budgets: dict[tuple[str, float], int] = {}
        self.dropped: set[tuple[str, float]] = set()  # pieces given up: their late lines are not shown
        self.bar: Any = None
        if bar:
            from tqdm import tqdm

            self.bar = tqdm(total=0, unit="candidate", desc="tracking (at most)", disable=None, leave=False)

    def line(self, text: str) -> None:
        if self.progress is None:
            return
        with self.lock:
            if self.bar is not None and not self.bar.disable:
                self.bar.clear()
            self.progress(text)
            if self.bar is not None and not self.bar.disable:
                self.bar.refresh()

    def started(self, piece: tuple[str, float], budget: int) -> None:
        with self.lock:
            self.budgets[piece], self.counts[piece] = budget, 0
            self._draw()

    def candidates(self, piece: tuple[str, float], count: int) -> None:
        with self.lock:
            self.counts[piece] = max(count, self.counts.get(piece, 0))
            self._draw()

    def finished(self, piece: tuple[str, float], count: int | None) -> None:
        """A piece done (``count``: its candidates) or cancelled (None: its budget is dropped)."""
        with self.lock:
            if count is None:
                self.dropped.add(piece)
                self.budgets.pop(piece, None)
                self.counts.pop(piece, None)
            else:
                self.budgets[piece] = self.counts[piece] = count
            self._draw()

    def event(self, event: tuple[float, dict[str, Any]]) -> None:
        """A worker's event (:data:`TOPIC`): a line or a candidate count."""
        message = event[1]
        piece = tuple(message["piece"])
        if piece in self.dropped:
            return
        if "line" in message:
            self.line(message["line"])
        elif "candidates" in message:
            self.candidates(piece, int(message["candidates"]))  # type: ignore[arg-type]

    def _draw(self) -> None:
        if self.bar is None:
            return
        self.bar.total = sum(self.budgets.values())
        self.bar.n = sum(self.counts.values())
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def synthesize_cases(
    robot: Robot, bounds: ModelBounds, task: Task, cases: Sequence[TrackingOptions], executor: Any = None,
    progress: Callable[[str], None] | None = None, bar: bool = False,
    beside: Sequence[tuple[Callable[..., Any], tuple[Any, ...]]] = (), beside_results: list[Any] | None = None,
) -> list[TrackingResult]:  # fmt: skip
    """The tracking synthesis of every case in ``cases``, their payloads' pieces on ``executor`` (default: here, one
    after the other). Pieces are started in the order (case 1, heaviest payload), (case 2, heaviest), (case 1, next
    payload), ..., as many at once as the executor has workers; a case's remaining pieces are cancelled once it is
    settled. The results are the same for any number of workers (module docstring). ``progress`` gets the pieces'
    lines as they come, and ``bar`` draws a bar over their candidates on a terminal.

    ``beside``: other work of the caller, ``(function, arguments)``, run on the same workers, never cancelled: it is
    started after the first fallback payloads' pieces and before any lighter one, so that a worker that would
    otherwise run a second speculation runs it (the run's verification of the chapter's sets). Its results, in
    order, are appended to ``beside_results``."""
    for options in cases:
        if not isinstance(options, TrackingOptions):
            raise InputError("options", options, "TrackingOptions")
        options.for_arm(arm_drives(robot).settings.velocity_period_s)
    executor = executor if executor is not None else InProcess()
    shown = _Progress(progress, bar)
    client = getattr(executor, "client", None)
    if client is not None:
        client.subscribe_topic(TOPIC, shown.event)
    try:
        found, finished, others = _run_pieces(robot, bounds, task, cases, executor, shown, beside)
    finally:
        if client is not None:
            client.unsubscribe_topic(TOPIC)
        shown.close()
    if beside_results is not None:
        beside_results.extend(others)
    results = []
    for c, options in enumerate(cases):
        searches = []
        for search in found[c]:
            if search is None:
                break
            searches.append(search)
            if search.settles:
                break
        results.append(decide(options, searches, finished[c]))
    return results


def _run_pieces(
    robot: Robot, bounds: ModelBounds, task: Task, cases: Sequence[TrackingOptions], executor: Any, shown: _Progress,
    beside: Sequence[tuple[Callable[..., Any], tuple[Any, ...]]] = (),
) -> tuple[list[list[PayloadSearch | None]], list[float], list[Any]]:  # fmt: skip
    """Start, gather and cancel the pieces (:func:`synthesize_cases`): per case, its payloads' pieces in payload
    order (None: not run), when the case was settled [s], and the results of the work run ``beside``."""
    here = isinstance(executor, InProcess)
    started = time.perf_counter()
    payloads = [payloads_of(options) for options in cases]
    found: list[list[PayloadSearch | None]] = [[None] * len(p) for p in payloads]
    memos = [SimulationMemo() for _ in cases]  # shared by a case's pieces when they run here
    pieces = [(c, p) for p in range(max(len(p) for p in payloads)) for c in range(len(cases)) if p < len(payloads[c])]
    # the work beside goes after the first fallbacks (payload index 1), before any second one
    cut = sum(1 for _, p in pieces if p <= 1)
    order: list[tuple[int, int]] = pieces[:cut] + [(-1, i) for i in range(len(beside))] + pieces[cut:]
    others: list[Any] = [None] * len(beside)
    started_beside: set[int] = set()
    running: dict[Any, tuple[int, int]] = {}
    finished: list[float] = [0.0] * len(cases)

    def pending() -> list[tuple[int, int]]:
        return [(c, p) for c, p in order
                if (c < 0 and p not in started_beside)
                or (c >= 0 and found[c][p] is None and (c, p) not in running.values()
                    and not settled(found[c], len(payloads[c])))]  # fmt: skip

    while True:
        for c, p in pending()[: max(0, executor.workers - len(running))]:
            if c < 0:
                function, arguments = beside[p]
                started_beside.add(p)
                running[executor.submit(function, *arguments)] = (c, p)
                continue
            options = dataclasses.replace(cases[c], payload_kg=payloads[c][p])
            piece = (options.key, options.payload_kg)
            shown.started(piece, budget_of(options))
            if here:
                handle = executor.submit(search_payload, robot, bounds, task, options, shown.line, memos[c],
                                         lambda count, piece=piece: shown.candidates(piece, count))  # fmt: skip
            else:
                handle = executor.submit(search_payload, robot, bounds, task, options, None, None, None, True)
            running[handle] = (c, p)
        if not running:
            break
        for handle in executor.wait_any(list(running)):
            if handle not in running:  # done together with a piece that settled its case: given up with the others
                continue
            c, p = running.pop(handle)
            if c < 0:
                others[p] = executor.gather([handle])[0]
                continue
            search = executor.gather([handle])[0]
            found[c][p] = search
            shown.finished((search.options.key, search.payload_kg), len(search.candidates))
            if settled(found[c], len(payloads[c])):
                finished[c] = time.perf_counter() - started
                late = [h for h, (case, _) in running.items() if case == c]
                executor.cancel(late)
                for h in late:
                    _, q = running.pop(h)
                    shown.finished((cases[c].key, payloads[c][q]), None)
                    by = next(i for i, f in enumerate(found[c]) if f is not None and f.settles)
                    shown.line(f"{cases[c].label}: settled with the {payloads[c][by]:g} kg payload; the "
                               f"{payloads[c][q]:g} kg search started beside it is given up")  # fmt: skip
    return found, finished, others


@dataclass(frozen=True, eq=False)
class FrontPoint:
    """One point of the margin front: the tracking synthesis under one margin requirement.

    Attributes:
        gain_margin: The required gain margin (both ways) at every breaking point and configuration.
        phase_margin_deg: The required phase margin [deg].
        result: The synthesis' result (its recommended set, its payload, its verdicts).
    """

    gain_margin: float
    phase_margin_deg: float
    result: TrackingResult

    def to_json(self) -> dict[str, Any]:
        recommended = self.result.recommended
        return {
            "gain_margin": self.gain_margin, "phase_margin_deg": self.phase_margin_deg,
            "recommended": recommended is not None, "certified_on_every_arm": self.result.certified,
            "payload_kg": None if recommended is None else self.result.options.payload_kg,
            "rms_position_mm": None if recommended is None else recommended.rms_position_mm,
            "rms_orientation_rad": None if recommended is None else recommended.rms_orientation_rad,
            "parameters": None if recommended is None else recommended.parameters,
            "candidates": self.result.evaluations, "wall_time_s": self.result.wall_time_s,
            "statement": self.result.statement,
        }  # fmt: skip


def margin_front(
    robot: Robot, bounds: ModelBounds, task: Task, options: TrackingOptions,
    requirements: Sequence[tuple[float, float]], executor: Any = None,
    progress: Callable[[str], None] | None = None, known: Sequence[FrontPoint] = (),
) -> list[FrontPoint]:  # fmt: skip
    """The tracking synthesis of ``options`` once per margin requirement ``(gain margin, phase margin [deg])``, the
    other options the same: what each requirement costs in tracking (RMS(p̃)) and in payload. ``known``: points
    already computed (a requirement found there is not searched again). In the requirements' order."""
    from ..sampled_data import MarginRequirement

    points = []
    for gain_margin, phase_margin_deg in requirements:
        requirement = MarginRequirement(gain_margin, phase_margin_deg)
        found = next((k for k in known if (k.gain_margin, k.phase_margin_deg) == (gain_margin, phase_margin_deg)),
                     None)  # fmt: skip
        if found is None:
            if progress:
                progress(f"margin front: gain margin {gain_margin:g}, phase margin {phase_margin_deg:g}°")
            result = synthesize_tracking(robot, bounds, task, dataclasses.replace(options, margins=requirement),
                                         progress, executor)  # fmt: skip
            found = FrontPoint(gain_margin, phase_margin_deg, result)
        points.append(found)
    return points


def format_front(points: Sequence[FrontPoint]) -> str:
    """The margin front as a table: per requirement, the recommended set's tracking, payload and verdict."""
    lines = ["Margin front (what each requirement costs):",
             "  gain margin  phase margin  RMS(p̃) [mm]  payload  certified on every arm"]  # fmt: skip
    for point in points:
        recommended = point.result.recommended
        if recommended is None:
            rms, payload, certified = "—", "—", "nothing to recommend"
        else:
            rms, payload = f"{recommended.rms_position_mm:.4g}", f"{point.result.options.payload_kg:g} kg"
            certified = "yes" if point.result.certified else "NO"
        lines.append(f"  {point.gain_margin:11g}  {point.phase_margin_deg:11g}°  {rms:>12}  {payload:>7}  "
                     f"{certified}")  # fmt: skip
    return "\n".join(lines)


def synthesize_tracking(
    robot: Robot, bounds: ModelBounds, task: Task, options: TrackingOptions | None = None,
    progress: Callable[[str], None] | None = None, executor: Any = None, bar: bool = False,
) -> TrackingResult:  # fmt: skip
    """Choose the gains that track the task best under the frozen-configuration certificate (the package's
    docstring), the payloads' pieces on ``executor`` (default: here); ``bar``: a bar over the candidates on a
    terminal."""
    return synthesize_cases(robot, bounds, task, [options or TrackingOptions()], executor, progress, bar)[0]
