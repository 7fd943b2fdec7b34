"""The Dask client of ``corrkit batch``: a local cluster, an existing scheduler, or a caller's client.

:func:`open_scheduler` starts (or connects to) the cluster, waits for workers, checks that they can
run corrkit's tasks (the same corrkit version), and gives each task a thread budget so that
several worker processes on one machine never oversubscribe its cores.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

from .batch_plan import BatchError

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def scheduler_kind(scheduler: Any) -> str:
    """How ``scheduler`` is recorded in the summary: ``processes``, ``local``, an address, or ``client``."""
    if scheduler is None or isinstance(scheduler, str):
        return scheduler or "processes"
    return "client"


@contextlib.contextmanager
def open_scheduler(scheduler: Any = "processes", workers: int | None = None, threads_per_worker: int | None = None,
                   dashboard: bool = True) -> Iterator[tuple[Any, dict[str, Any]]]:
    """A ``distributed.Client`` for ``scheduler`` (see :func:`match_collection`), and facts about it.

    A local cluster is started here and closed on exit; an existing cluster or client is left running.
    """
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError("corrkit batch needs dask and distributed",
                         fix="Install them with: pip install 'corrkit[batch]'.") from None
    from .threads import available_cores

    info: dict[str, Any] = {"kind": scheduler_kind(scheduler)}
    local_cluster = scheduler is None or isinstance(scheduler, str) and scheduler in ("processes", "local")
    with contextlib.ExitStack() as stack:
        if local_cluster:
            local = scheduler == "local"
            cores = available_cores()
            count = 1 if local else int(workers if workers is not None else
                                        max(1, cores // int(threads_per_worker or 1)))
            threads = int(threads_per_worker or max(1, cores // max(count, 1)))
            if local and workers not in (None, 1):
                raise BatchError("--scheduler local runs one worker in this process",
                                 fix="Use --scheduler processes for several workers.")
            if count < 1:
                raise BatchError("--workers must be at least 1")
            if local:
                from .batch_tasks import setup_worker_process

                setup_worker_process()  # on this (main) thread: the in-process worker's tasks run on another
            env = {name: str(threads) for name in _THREAD_VARIABLES}
            with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in env.items()}):
                cluster = stack.enter_context(LocalCluster(
                    n_workers=count, threads_per_worker=1, processes=not local, silence_logs=logging.ERROR,
                    dashboard_address=":0",  # a free port, also for the scheduler's HTTP server without dashboard
                    scheduler_kwargs={"dashboard": dashboard and _has_dashboard()},
                    **({} if local else {"env": env})))
            client = stack.enter_context(Client(cluster))
        elif isinstance(scheduler, str):
            try:
                client = stack.enter_context(Client(scheduler, timeout="20s"))
            except (OSError, TimeoutError) as exc:
                raise BatchError(f"cannot reach the Dask scheduler at {scheduler} ({exc})",
                                 fix="Start one with 'dask scheduler' and 'dask worker ADDRESS', or use "
                                 "--scheduler processes for a local cluster.") from None
        else:
            client = scheduler  # a distributed.Client owned by the caller
        _check_workers(client, info, threads_per_worker)
        info["address"] = client.scheduler.address
        info["dashboard"] = _dashboard_link(client) if dashboard and (_has_dashboard() or not local_cluster) else None
        yield client, info


def _has_dashboard() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _dashboard_link(client) -> str | None:
    try:
        return client.dashboard_link if client.scheduler_info().get("services", {}).get("dashboard") else None
    except Exception:  # noqa: BLE001 - the link is a convenience
        return None


def _check_workers(client, info: dict[str, Any], threads_per_worker: int | None) -> None:
    """Wait for at least one worker, and check that the workers can run corrkit's tasks."""
    from . import __version__
    from .batch_tasks import CorrkitWorkerPlugin, worker_info

    try:
        client.wait_for_workers(1, timeout=60)
    except TimeoutError:
        raise BatchError(f"the Dask scheduler at {client.scheduler.address} has no workers",
                         fix="Start workers with 'dask worker ADDRESS' on machines that see the meshes.") from None
    try:
        client.register_plugin(CorrkitWorkerPlugin())
        facts = client.run(worker_info)
    except Exception as exc:  # noqa: BLE001 - the worker's own error, reported as one line
        raise BatchError(f"the Dask workers cannot run corrkit ({type(exc).__name__}: {exc})",
                         fix="Install the same corrkit (pip install 'corrkit[batch]') on every worker.") from None
    info["workers"] = len(facts)
    # Each task's thread budget: the cores of a host shared among all task slots of its workers, so
    # several worker processes on one machine never oversubscribe it.
    slots: dict[str, int] = {}
    cores: dict[str, int] = {}
    nthreads = client.nthreads()
    for address, fact in facts.items():
        slots[fact["host"]] = slots.get(fact["host"], 0) + int(nthreads.get(address, 1))
        cores[fact["host"]] = int(fact["cores"])
    info["task_threads"] = int(threads_per_worker or max(1, min(cores[h] // max(1, slots[h]) for h in slots)))
    versions = sorted({f["corrkit"] for f in facts.values()})
    if versions != [__version__]:
        import warnings

        warnings.warn(f"the workers run corrkit {', '.join(versions)}, this client {__version__}; maps may "
                      "differ from 'corrkit match'", stacklevel=3)
