"""Worker processes that stop with their parent, and solves that Ctrl-C can stop.

Ctrl-C in a terminal sends SIGINT to the whole foreground process group: the workers too.
A worker that handles it as its parent does raises ``KeyboardInterrupt`` in the middle of its
task and prints its own traceback, while ``ProcessPoolExecutor``'s context manager waits for
every running task before it returns, so the parent stops seconds after the key press. Here
the workers ignore SIGINT, and the parent, on any exception (``KeyboardInterrupt`` included),
cancels the queued tasks and terminates the workers before it re-raises.

``interruptible`` is for a C++ solver that polls for Ctrl-C and turns it into a status of its
own (CasADi's IPOPT interface: ``NonIpopt_Exception_Thrown``): it records that SIGINT came,
so the caller can raise ``KeyboardInterrupt`` instead of reporting a solver failure.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

_TERMINATE_WAIT_S = 1.0
"""How long a terminated worker is given to exit before it is killed [s]."""


def _start_worker(initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides (module docstring)
    if initializer is not None:
        initializer(*initargs)


@contextlib.contextmanager
def process_pool(workers: int, start_method: str = "spawn",
                 initializer: Callable[..., Any] | None = None, initargs: tuple = (),
                 preload: tuple[str, ...] = ()) -> Iterator[concurrent.futures.Executor]:
    """A ``ProcessPoolExecutor`` of ``workers`` processes started with ``start_method``
    (``spawn`` or ``forkserver``; ``preload``: modules the fork server imports once) whose
    workers ignore SIGINT; on an exception in the ``with`` body the queued tasks are cancelled
    and the workers terminated (killed after ``_TERMINATE_WAIT_S``) before it propagates."""
    context = multiprocessing.get_context(start_method)
    if start_method == "forkserver" and preload:
        context.set_forkserver_preload(list(preload))
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_start_worker,
        initargs=(initializer, initargs))
    try:
        yield pool
    except BaseException:
        terminate_pool(pool)
        raise
    pool.shutdown(wait=True)


def terminate_pool(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Cancel ``pool``'s queued tasks and end its worker processes now."""
    # the executor has no public way to stop running tasks (Python 3.14 adds
    # terminate_workers); its process table is read before shutdown clears it
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(_TERMINATE_WAIT_S)
            if process.is_alive():
                process.kill()
                process.join(_TERMINATE_WAIT_S)


class InterruptRecord:
    """Whether SIGINT arrived inside an ``interruptible`` block."""

    def __init__(self) -> None:
        self.interrupted = False


@contextlib.contextmanager
def interruptible() -> Iterator[InterruptRecord]:
    """Record SIGINT during the block, and still raise ``KeyboardInterrupt`` where Python
    code runs (so a solver that polls Python's signal state stops at its next poll). In a
    thread other than the main one, where signal handlers cannot be set, or where SIGINT is
    ignored (a ``process_pool`` worker), nothing is recorded and SIGINT behaves as before."""
    record = InterruptRecord()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN):
        yield record
        return

    def on_interrupt(signum: int, frame: Any) -> None:
        record.interrupted = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_interrupt)
    try:
        yield record
    finally:
        signal.signal(signal.SIGINT, previous)
