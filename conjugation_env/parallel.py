"""Run many independent tasks on a local process pool or on Ray: one executor for
``sweep``, ``validate`` and ``evaluate``.

:func:`run_tasks` calls ``fn(**kwargs)`` for each ``kwargs`` of a list and
yields :class:`Outcome` objects as the tasks finish (in completion order;
``Outcome.index`` is the task's position in the list).  A task that raises
does not stop the others: its outcome carries the error text and traceback.

Backends (:data:`BACKENDS`):

``process``
    :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
    processes (default: the machine's CPU count); ``workers=1`` runs the tasks
    one after another in this process.
``ray``
    Ray tasks (one CPU each).  Without ``address`` a local Ray instance with
    ``workers`` CPUs is started (and shut down at the end); with ``address``
    (``"auto"``, ``"HOST:6379"`` or ``"ray://HOST:10001"``) the tasks go to
    that cluster, at most ``workers`` at a time when ``workers`` is given.
    If Ray is already initialised in this process (``ray.init(...)``), that
    session is used and left running.  Ray is imported only here, only when
    asked for; every node needs this package installed (same version).

``fn`` must be a module-level function (it is pickled by reference) and its
arguments and result picklable.  At most ``workers`` tasks are in flight at
once (Ray: one CPU each), so an interrupted run cancels only tasks that had
not started or were running.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["run_tasks", "Outcome", "BackendError", "BACKENDS", "default_workers"]

BACKENDS = ("process", "ray")


class BackendError(RuntimeError):
    """A backend cannot be used (Ray missing, a bad address, a bad worker count)."""


@dataclass(frozen=True)
class Outcome:
    """The result of one task: ``value`` when ``ok``, else ``error`` (``"Type: message"``)
    and ``traceback``; ``seconds``: wall time of the call in its worker; ``host``:
    the worker's host name and process id."""

    index: int
    ok: bool
    value: Any = None
    error: str | None = None
    traceback: str | None = None
    seconds: float = 0.0
    host: str = ""


def default_workers() -> int:
    """The number of CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _capture(fn: Callable[..., Any], kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Call ``fn(**kwargs)`` and report, never raise (runs in the worker)."""
    host = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        value = fn(**kwargs)
    except Exception as e:  # noqa: BLE001 - reported to the caller with its traceback
        return {"ok": False, "error": f"{type(e).__name__}: {e}",
                "traceback": traceback.format_exc(), "seconds": time.perf_counter() - t0,
                "host": host}
    return {"ok": True, "value": value, "seconds": time.perf_counter() - t0, "host": host}


def _outcome(index: int, rep: Mapping[str, Any]) -> Outcome:
    return Outcome(index=index, ok=rep["ok"], value=rep.get("value"), error=rep.get("error"),
                   traceback=rep.get("traceback"), seconds=float(rep.get("seconds", 0.0)),
                   host=str(rep.get("host", "")))


def run_tasks(fn: Callable[..., Any], tasks: Sequence[Mapping[str, Any]], *,
              backend: str = "process", workers: int | None = None,
              address: str | None = None) -> Iterator[Outcome]:
    """Run ``fn(**kw)`` for every ``kw`` in ``tasks``; yield outcomes as they finish.

    Closing the generator early (``break``, an exception, Ctrl-C in the
    consumer) cancels the tasks not yet finished.
    """
    if backend not in BACKENDS:
        raise BackendError(f"backend={backend!r}: expected one of {', '.join(BACKENDS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise BackendError(f"workers={workers!r}: expected an integer >= 1")
    if address is not None and backend != "ray":
        raise BackendError(f"address={address!r} is only used by the ray backend "
                           "(--backend ray)")
    if not tasks:
        return
    if backend == "ray":
        yield from _run_ray(fn, tasks, workers, address)
    else:
        yield from _run_processes(fn, tasks, workers or default_workers())


def _run_processes(fn: Callable[..., Any], tasks: Sequence[Mapping[str, Any]],
                   workers: int) -> Iterator[Outcome]:
    if workers == 1 or len(tasks) == 1:
        for i, kw in enumerate(tasks):
            yield _outcome(i, _capture(fn, kw))
        return
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)))
    pending: dict[Any, int] = {}
    nxt = 0
    try:
        while nxt < len(tasks) or pending:
            while nxt < len(tasks) and len(pending) < workers:
                pending[pool.submit(_capture, fn, tasks[nxt])] = nxt
                nxt += 1
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=pending.__getitem__):
                yield _outcome(pending.pop(fut), fut.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise BackendError("the ray backend needs Ray: pip install 'conjugation_env[ray]' "
                           "(or pip install ray)") from None
    return ray


def _run_ray(fn: Callable[..., Any], tasks: Sequence[Mapping[str, Any]], workers: int | None,
             address: str | None) -> Iterator[Outcome]:
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        kw: dict[str, Any] = {"include_dashboard": False, "logging_level": "WARNING"}
        try:
            if address:
                ray.init(address=address, **kw)
            else:
                ray.init(num_cpus=workers or default_workers(), **kw)
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise BackendError(f"cannot start or reach Ray"
                               f"{f' at {address!r}' if address else ''}: {e}") from None
        started = True
    try:
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(num_cpus=1, max_retries=0)(_capture)
        pending: dict[Any, int] = {}
        nxt = 0
        try:
            while nxt < len(tasks) or pending:
                while nxt < len(tasks) and len(pending) < limit:
                    pending[remote.remote(fn, dict(tasks[nxt]))] = nxt
                    nxt += 1
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    i = pending.pop(ref)
                    try:
                        rep = ray.get(ref)
                    except Exception as e:  # noqa: BLE001 - a worker died, or the task was lost
                        rep = {"ok": False, "error": f"{type(e).__name__}: {e}",
                               "traceback": traceback.format_exc()}
                    yield _outcome(i, rep)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()
