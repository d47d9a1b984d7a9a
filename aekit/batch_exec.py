"""Run independent tasks in-process or on dask.distributed, with a progress bar.

Used by :mod:`aekit.batch` (one task per group of recorder files) and :mod:`aekit.sweep` (one task
per simulation run). A task is ``fn(group) -> list of results``, one result per item of the group,
and must be a module-level function so that dask can pickle it by reference.

- ``workers == 1`` and no scheduler: the tasks run in this process; dask is never imported.
- ``workers > 1``: a :class:`distributed.LocalCluster` with ``workers`` processes of one thread.
- ``scheduler`` (address or an existing :class:`distributed.Client`), ``scheduler_file``, or
  the environment variable ``DASK_SCHEDULER_ADDRESS`` (when ``workers == 1``): an existing cluster.

Robustness comes from dask itself: a task whose worker dies is rerun elsewhere (up to dask's
``distributed.scheduler.allowed-failures``). A group whose task is finally lost (e.g. a file that
crashes the interpreter) is split into single items and resubmitted, so one bad input cannot take
its neighbours down; a single item that is lost is rerun once more alone on the cluster (a task
queued behind a crashing one is suspect too) and, lost again, becomes the failure result built
by ``on_lost``.
The order in which tasks finish never matters: callers key results by item, not by arrival.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from aekit.errors import ParameterError

__all__ = ["DIST_HINT", "Executor", "dask_client", "wants_dask"]

DIST_HINT = "pip install 'aekit[dist]'"
_ENV = "DASK_SCHEDULER_ADDRESS"


def wants_dask(workers: int, scheduler: Any = None, scheduler_file: str | None = None) -> bool:
    """True when these settings need dask.distributed (else the work runs in-process)."""
    return bool(workers > 1 or scheduler is not None or scheduler_file or os.environ.get(_ENV))


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ParameterError(
            f"--workers/--scheduler need dask.distributed, which is not installed ({DIST_HINT}, "
            "the optional extra 'dist')"
        ) from exc
    return distributed


@contextlib.contextmanager
def dask_client(
    workers: int = 1, scheduler: Any = None, scheduler_file: str | None = None
) -> Iterator[Any]:
    """Yield a :class:`distributed.Client` for these settings; close what was opened here.

    An existing ``Client`` passed as ``scheduler`` is used as is and left open.
    """
    distributed = _import_distributed()
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    if scheduler is not None and scheduler_file:
        raise ParameterError("--scheduler and --scheduler-file: give one of them, not both")
    if scheduler is None and not scheduler_file and workers == 1:
        scheduler = os.environ.get(_ENV) or None
    if scheduler is not None or scheduler_file:
        target = scheduler if scheduler is not None else f"file {scheduler_file}"
        try:
            if scheduler is not None:
                client = distributed.Client(address=str(scheduler), timeout="20s")
            else:
                client = distributed.Client(scheduler_file=str(scheduler_file), timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"--scheduler: cannot connect to {target} ({exc})") from exc
        try:
            yield client
        finally:
            client.close()
        return
    # Local cluster: one thread per process so numeric code never oversubscribes the cores.
    # The nanny's default MALLOC_TRIM_THRESHOLD_=65536 for workers disables glibc's dynamic
    # mmap threshold, so every large numpy temporary becomes a fresh mmap + page faults: the
    # signal chain ran 1.6-2x slower per file in a worker than in-process (measured on this
    # machine, benchmarks/bench_batch.py). Unset it (None removes a pre-spawn variable); the
    # thread limits (OMP/MKL/OpenBLAS = 1) are kept.
    import dask

    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        cluster = distributed.LocalCluster(
            n_workers=int(workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
    try:
        with distributed.Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def _progress_bar(total: int, progress: bool | None, unit: str, desc: str):
    """A tqdm bar on a terminal (or when forced), else a no-op object with the same methods."""
    show = sys.stderr.isatty() if progress is None else bool(progress)
    if show:
        try:
            from tqdm import tqdm

            return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False)
        except ImportError:  # tqdm is optional; no bar then
            pass
    return _NoBar()


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


class Executor:
    """Run groups of items through ``fn`` in-process or on dask; collect results.

    Parameters
    ----------
    workers : int
        1 runs in-process (unless a scheduler is given); N > 1 starts a local dask cluster.
    scheduler : str or distributed.Client, optional
        Address of (or client to) an existing dask scheduler.
    scheduler_file : str, optional
        Scheduler file of an existing dask cluster.
    progress : bool, optional
        Progress bar on stderr; ``None`` shows it only on a terminal.
    """

    def __init__(
        self,
        workers: int = 1,
        scheduler: Any = None,
        scheduler_file: str | None = None,
        progress: bool | None = None,
    ) -> None:
        if int(workers) < 1:
            raise ParameterError(f"workers: must be >= 1, got {workers}")
        self.workers = int(workers)
        self.scheduler = scheduler
        self.scheduler_file = scheduler_file
        self.progress = progress
        self.backend = "dask" if wants_dask(self.workers, scheduler, scheduler_file) else "local"
        self.dask_version: str | None = None
        self.cluster_workers: int | None = None  # workers of the dask cluster when used

    def run(
        self,
        fn: Callable[[list[Any]], list[Any]],
        groups: Sequence[list[Any]],
        on_lost: Callable[[Any, BaseException], Any],
        *,
        unit: str = "task",
        desc: str = "aekit",
    ) -> list[Any]:
        """Run ``fn`` on every group; return all results (in no particular order)."""
        total = sum(len(g) for g in groups)
        bar = _progress_bar(total, self.progress, unit, desc)
        try:
            if self.backend == "local":
                out: list[Any] = []
                for group in groups:
                    res = fn(list(group))
                    out.extend(res)
                    bar.update(len(res))
                return out
            return self._run_dask(fn, groups, on_lost, bar)
        finally:
            bar.close()

    def _run_dask(self, fn, groups, on_lost, bar) -> list[Any]:
        distributed = _import_distributed()
        self.dask_version = distributed.__version__
        out: list[Any] = []
        quarantine: list[Any] = []
        with dask_client(self.workers, self.scheduler, self.scheduler_file) as client:
            self.cluster_workers = len(client.scheduler_info().get("workers", {}))
            pending: dict[Any, list[Any]] = {}
            for group in groups:
                fut = client.submit(fn, list(group), pure=False)
                pending[fut] = list(group)
            done = distributed.as_completed(list(pending))
            for fut in done:
                group = pending.pop(fut)
                try:
                    res = fut.result()
                except Exception:  # KilledWorker, or an error escaping fn
                    if len(group) > 1:
                        # isolate the culprit: resubmit the items one by one
                        for item in group:
                            f1 = client.submit(fn, [item], pure=False)
                            pending[f1] = [item]
                            done.add(f1)
                    else:
                        quarantine.append(group[0])
                    continue
                finally:
                    fut.release()
                out.extend(res)
                bar.update(len(res))
            # A lost single item may be innocent: a task queued on the same worker as one that
            # crashed it is counted as suspect too. Rerun each alone, one at a time, so that
            # only a real culprit is lost again.
            for item in quarantine:
                fut = client.submit(fn, [item], pure=False)
                try:
                    res = fut.result()
                except Exception as exc:
                    res = [on_lost(item, exc)]
                finally:
                    fut.release()
                out.extend(res)
                bar.update(len(res))
        return out
