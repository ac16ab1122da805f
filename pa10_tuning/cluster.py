"""Where the heavy work of a stage runs: in this process, or on one Dask cluster shared by every stage of a run.

A stage hands its independent pieces of work (a chunk of configurations to check, an arm to verify, a run to
simulate) to an :class:`Executor` and gathers their results in the order it submitted them, so that the numbers
never depend on how many workers there are or on the order in which they finish:

* :class:`InProcess` runs each piece when it is submitted, here (library calls, tests);
* :class:`Cluster` is a ``dask.distributed`` client: a ``LocalCluster`` of single-threaded worker processes
  started once (:func:`local_cluster`, one per core by default) or an existing scheduler given by its address
  (``tcp://host:port``), where the very same code runs. ``pa10-tune run`` starts one and hands it to the tracking
  syntheses, the verifications and the campaign in turn; ``tune``, ``verify`` and ``campaign`` start their own.

Data that several pieces need (a robot, the frozen plants of a chunk of configurations) is placed once
(:meth:`Executor.scatter`, or the result of a submitted piece) and passed by its handle: on a cluster it stays on
the worker that holds it, and the pieces that take it run there.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Protocol

from .errors import InputError

#: Dask settings of the local cluster's workers. The workers' statistical profiler (a stack sample every 10 ms on
#: each worker's event loop) took a quarter of the throughput when two workers filled the two cores (measured:
#: 130 ms per compiled 20 s run against 102 ms without it, and 101 ms in one process without Dask); no stage
#: reads the profiles.
LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


class Executor(Protocol):
    """Runs pieces of work and returns their results in the order asked for."""

    @property
    def workers(self) -> int:
        """How many pieces can run at once."""
        ...

    def submit(self, function: Callable[..., Any], *args: Any) -> Any:
        """Start ``function(*args)``; a handle to its result (handles among ``args``, also inside lists and tuples,
        are replaced by their results)."""
        ...

    def gather(self, handles: Sequence[Any]) -> list[Any]:
        """The results of ``handles``, in their order."""
        ...

    def scatter(self, value: Any) -> Any:
        """A handle to ``value``, placed once where the pieces that take it will run."""
        ...

    def wait_any(self, handles: Sequence[Any]) -> list[Any]:
        """Wait until at least one of ``handles`` is done; those done, in the order given."""
        ...

    def cancel(self, handles: Sequence[Any]) -> None:
        """Give up pieces whose results are no longer needed (those already done are dropped)."""
        ...


class _Done:
    """The result of a piece that :class:`InProcess` ran when it was submitted."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value


def _resolve(value: Any) -> Any:
    if isinstance(value, _Done):
        return value.value
    if isinstance(value, list):
        return [_resolve(v) for v in value]
    if isinstance(value, tuple):
        return tuple(_resolve(v) for v in value)
    return value


class InProcess:
    """An :class:`Executor` that runs every piece here, when it is submitted."""

    @property
    def workers(self) -> int:
        return 1

    def submit(self, function: Callable[..., Any], *args: Any) -> _Done:
        return _Done(function(*(_resolve(a) for a in args)))

    def gather(self, handles: Sequence[Any]) -> list[Any]:
        return [_resolve(h) for h in handles]

    def scatter(self, value: Any) -> _Done:
        return _Done(value)

    def wait_any(self, handles: Sequence[Any]) -> list[Any]:
        return list(handles)  # each piece ran when it was submitted

    def cancel(self, handles: Sequence[Any]) -> None:
        return None


def local_cluster(workers: int | None = None) -> Any:
    """A ``dask.distributed.LocalCluster`` of ``workers`` single-threaded processes (default one per core), with
    :data:`LOCAL_WORKER_CONFIG`."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set(LOCAL_WORKER_CONFIG):  # the nannies hand the config to their workers when they start them
        return LocalCluster(
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=40,
        )  # fmt: skip


def check_workers(workers: int | None, option: str = "workers") -> None:
    """Refuse a number of worker processes below 1 (None: one per core)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(option, workers, "a number of worker processes >= 1")


class Cluster:
    """A Dask client as an :class:`Executor`: on a ``LocalCluster`` it starts (``workers`` processes, default one
    per core) or on the scheduler at ``scheduler``. Close it (or use it as a context manager) when done."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None) -> None:
        from dask.distributed import Client

        check_workers(workers)
        self.local: Any = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError("scheduler", scheduler, f"the address of a running Dask scheduler ({exc})") from exc
        else:
            self.local = local_cluster(workers)
            self.client = Client(self.local)
        self.scheduler = scheduler

    @property
    def workers(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def submit(self, function: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(function, *args, pure=False)

    def gather(self, handles: Sequence[Any]) -> list[Any]:
        return list(self.client.gather(list(handles)))

    def scatter(self, value: Any) -> Any:
        return self.client.scatter(value, hash=False, broadcast=True)

    def wait_any(self, handles: Sequence[Any]) -> list[Any]:
        from dask.distributed import wait

        done = wait(list(handles), return_when="FIRST_COMPLETED").done
        return [h for h in handles if h in done]

    def cancel(self, handles: Sequence[Any]) -> None:
        if handles:
            self.client.cancel(list(handles))

    def describe(self) -> str:
        where = self.scheduler or "a local cluster"
        return f"{self.workers} Dask worker{'s' if self.workers != 1 else ''} on {where}"

    def close(self) -> None:
        self.client.close()
        if self.local is not None:
            self.local.close()

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def executor_for(workers: int | None = None, scheduler: str | None = None) -> Iterator[InProcess | Cluster]:
    """The executor of a command's ``--workers`` and ``--scheduler``: this process for one worker and no scheduler,
    else a :class:`Cluster` (a local one of ``workers`` processes, default one per core, or the scheduler's), closed
    when the block ends. The numbers are the same either way."""
    check_workers(workers)
    count = workers if workers is not None else (os.cpu_count() or 1)
    if scheduler is None and count == 1:
        yield InProcess()
        return
    cluster = Cluster(workers, scheduler)
    try:
        yield cluster
    finally:
        cluster.close()


def describe_executor(executor: object) -> str:
    """Where an executor runs its pieces, in words."""
    if isinstance(executor, Cluster):
        return executor.describe()
    return "this process"
