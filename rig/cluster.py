"""Where independent work runs: in this process, on a local Dask cluster, or on an existing one.

Every command whose work splits into independent tasks (the files of an archive read and
conditioned, the groups of a generic damper fit, the samples of a Monte-Carlo study) hands
them to a :class:`Runner`: ``runner.map(fn, items)`` returns ``[fn(item) for item in items]``,
in the items' order whatever order the tasks finish in, so that the same inputs give the
same results, and the same bytes of every file written from them, serially, on a local
cluster or on a remote one.

Where (:class:`Where`, the command line's ``--serial``, ``--workers N``, ``--scheduler``):

- ``--serial``: in this process, without Dask;
- ``--scheduler tcp://HOST:PORT`` (or the ``DASK_SCHEDULER_ADDRESS`` environment variable,
  Dask's own convention): an existing cluster, whose workers must have isu-bench installed;
- by default (neither flag): in this process while that is quicker, on a local cluster once it
  pays. The batch starts here; once its first tasks have run and the rest would take more than
  :data:`LOCAL_WORTH_S` seconds here (in a batch of at least :data:`LOCAL_MIN_TASKS`), a local
  cluster of one single-threaded worker process per core is started and takes the rest. A local cluster costs 2 to 4 s
  to start on a 2-core machine (its workers import numpy, pandas and casadi): a small fit, the
  paper's campaign or the demo never pay it, and a 100-file archive does. On a one-core machine
  it is never started. ``--workers N`` starts it for any batch of two tasks or more.

On a cluster the items are cut into :data:`CHUNKS_PER_WORKER` Dask tasks per worker, each running
its items in order: a Dask task costs a few milliseconds of scheduling and transfer, more than a
study's sample or a small file takes, and a few tasks per worker still balance the load and
lose little when a worker dies.

The local cluster listens on 127.0.0.1 only (scheduler, workers, nannies and their HTTP servers,
the dashboard among them, at free ports); nothing of it is reachable from another machine. Its workers run one thread each, and numerical libraries
inside a task are held to one thread (BLAS by Dask's nanny, casadi's thread maps through
:data:`THREADS_ENV`, set on every worker of any cluster by a worker plugin), so that two
workers on two cores do not fight over them.

Faults: a task whose worker dies is run again on another (Dask's scheduler does this, up to
its ``allowed-failures``); a task that fails on bad input (an :class:`~isu_bench.rig.errors.IsuError`)
fails the batch with the same exception, type and one-line message, that the serial path
raises, never a remote traceback: the first failing item in the items' order is the one
reported, as in a serial loop. Python warnings a task raises are shown once here, as the
serial path shows them. Progress is a tqdm bar on stderr (off under ``--quiet``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from importlib import import_module

from isu_bench.rig.errors import IsuError

LOCAL_WORTH_S = 15.0  # the default starts a local cluster when the batch's rest would take longer than this here
LOCAL_PROBE = 3  # tasks run here before the rest's time is judged (the first's time is not: it pays the imports)
LOCAL_MIN_TASKS = 64  # a smaller batch never starts one by default, however slow (the paper's campaign is 44 runs)
CHUNKS_PER_WORKER = 4  # Dask tasks per worker a batch is cut into: a few, for balance; not one per item, for overhead
THREADS_ENV = "ISU_BENCH_CASADI_THREADS"  # the threads casadi's maps use inside a task (identify/core/problem.py reads it)
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
LOOPBACK = "127.0.0.1"


@dataclass(frozen=True)
class Where:
    """Where a command's tasks run (the command line's --serial, --workers, --scheduler)."""

    serial: bool = False
    scheduler: str | None = None  # an existing cluster's address; None: DASK_SCHEDULER_ADDRESS, else local
    workers: int | None = None  # the local cluster's workers; None: one per core
    quiet: bool = False

    def __post_init__(self):
        if self.serial and (self.scheduler or self.workers):
            raise IsuError("--serial runs without Dask: leave out --scheduler and --workers")
        if self.scheduler and self.workers:
            raise IsuError("--workers sizes the local cluster; an existing cluster (--scheduler) has its own workers")
        if self.workers is not None and self.workers < 1:
            raise IsuError(f"--workers: {self.workers} must be at least 1")

    def address(self) -> str | None:
        """The existing cluster's address asked for (the flag, else the environment), checked; None for none."""
        address = self.scheduler or (None if self.serial or self.workers else os.environ.get(SCHEDULER_ENV) or None)
        if address is None:
            return None
        return check_address(address, "--scheduler" if self.scheduler else SCHEDULER_ENV)


def check_address(address: str, what: str) -> str:
    """A scheduler address of the form tcp://HOST:PORT (or tls://, ws://, wss://, inproc://), or a one-line refusal."""
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    host, colon, port = rest.rpartition(":")
    valid = scheme in ("tcp", "tls", "ws", "wss") and colon and host and port.isdigit() and 0 < int(port) < 65536
    if not valid:
        raise IsuError(f"{what}: {address!r} is not a scheduler address; give tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786")
    return f"{scheme}://{host}:{port}"


def local_workers(asked: int | None) -> int:
    """The local cluster's workers: as asked, else one per core this process may use."""
    if asked is not None:
        return asked
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class _Failed:
    """An IsuError a task raised, carried back as data (type and message), so that no remote traceback comes with it."""

    module: str
    name: str
    message: str
    attributes: dict = field(default_factory=dict)

    @classmethod
    def of(cls, exc: IsuError) -> "_Failed":
        return cls(type(exc).__module__, type(exc).__qualname__, str(exc), dict(vars(exc)))

    def error(self) -> IsuError:
        try:
            kind = getattr(import_module(self.module), self.name)
        except (ImportError, AttributeError):  # pragma: no cover - a worker with another version
            kind = IsuError
        exc = Exception.__new__(kind)
        Exception.__init__(exc, self.message)
        exc.__dict__.update(self.attributes)
        return exc


@dataclass(frozen=True)
class _Outcome:
    value: object
    failure: _Failed | None
    warnings: tuple  # (message, category, filename, lineno, module)


def _run_task(fn, item) -> _Outcome:
    """One task, in a worker or here: its value, or the IsuError it raised as data; the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            value, failure = fn(item), None
        except IsuError as exc:
            value, failure = None, _Failed.of(exc)
    shown = tuple((str(w.message), w.category, w.filename, w.lineno) for w in caught)
    return _Outcome(value, failure, shown)


def _run_chunk(fn, items) -> list:
    """Several items in one Dask task, in order, up to the first failure (as a serial loop)."""
    out = []
    for item in items:
        out.append(_run_task(fn, item))
        if out[-1].failure is not None:
            break
    return out


def _replay(outcomes) -> list:
    """The values in order; the first failure in the items' order raised; the warnings shown once each."""
    seen = set()
    for outcome in outcomes:
        for message, category, filename, lineno in outcome.warnings:
            if (message, category) not in seen:
                seen.add((message, category))
                warnings.warn_explicit(message, category, filename, lineno)
        if outcome.failure is not None:
            raise outcome.failure.error()
    return [o.value for o in outcomes]


def _one_thread_setup() -> None:
    """In a worker: numerical libraries inside a task use one thread (casadi's maps, and BLAS where settable)."""
    os.environ[THREADS_ENV] = "1"
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _one_thread_plugin():
    """A Dask worker plugin running :func:`_one_thread_setup` on every worker (built here: importing Dask is slow)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class OneThread(WorkerPlugin):
        name = "isu-bench-one-thread"

        def setup(self, worker=None):
            _one_thread_setup()

    return OneThread()


class Runner:
    """Runs a batch of independent tasks (see the module notes); use as a context manager, or :meth:`close`."""

    def __init__(self, where: Where | None = None, *, log=None):
        self.where = where or Where()
        self.log = log or (lambda text: print(text, file=sys.stderr))
        self._address = self.where.address()
        self._client = None
        self._cluster = None
        self.tasks_run = 0

    # --- context -----------------------------------------------------------------------------------
    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the local cluster this runner started (an existing cluster is left running); idempotent."""
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        with contextlib.suppress(Exception):
            if client is not None:
                client.close()
        with contextlib.suppress(Exception):
            if cluster is not None:
                cluster.close()

    # --- where ---------------------------------------------------------------------------------------
    @property
    def distributed(self) -> bool:
        """Whether tasks may go to Dask (an existing cluster, or a local one now or once a batch makes it pay)."""
        if self.where.serial:
            return False
        return self._address is not None or self.where.workers is not None or local_workers(None) > 1

    def _now_on_cluster(self, tasks: int) -> bool:
        """Whether a batch of ``tasks`` goes to Dask from its start (else it starts here, see the module notes)."""
        if self.where.serial or tasks == 0:
            return False
        if self._address is not None or self._client is not None:
            return True
        return self.where.workers is not None and tasks >= 2

    def _worth_starting(self, durations: list, left: int) -> bool:
        """Whether the default should start a local cluster for the ``left`` tasks, those done having taken ``durations``.

        A task's time is judged on those after the first (which pays this process's first imports, as each worker's
        first would) by their median, so that a slow start does not start a cluster for a batch a second long."""
        if self.where.serial or self.where.workers is not None or self._address is not None:
            return False
        if len(durations) < LOCAL_PROBE or len(durations) + left < LOCAL_MIN_TASKS:
            return False
        workers = local_workers(None)
        typical = sorted(durations[1:])[(len(durations) - 1) // 2]
        return workers > 1 and left >= 2 * workers and typical * left > LOCAL_WORTH_S

    @property
    def client(self):
        """The Dask client, connecting or starting the cluster on first use."""
        if self._client is None:
            self._client = self._connect()
        return self._client

    def _connect(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - a dependency
            raise IsuError("dask.distributed is not installed: pip install 'distributed', or run with --serial") from None
        logging.getLogger("distributed").setLevel(logging.ERROR)
        if self._address is not None:
            try:
                client = Client(self._address, timeout="10s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise IsuError(f"--scheduler {self._address}: cannot reach a Dask scheduler there ({_reason(exc)}); start "
                               f"one (`dask scheduler`) or give another address") from None
            self._announce(client, f"Dask cluster at {self._address}, {len(client.scheduler_info()['workers'])} worker(s)")
        else:
            workers = local_workers(self.where.workers)
            dashboard = f"{LOOPBACK}:0"  # a free port on loopback (its HTTP routes serve even without Bokeh)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host=LOOPBACK, scheduler_port=0,
                    dashboard_address=dashboard, worker_dashboard_address=None, silence_logs=logging.ERROR,
                    env={THREADS_ENV: "1"},
                )
            client = Client(self._cluster, set_as_default=False)
            self._announce(client, f"local Dask cluster on {LOOPBACK}, {workers} worker(s)")
        client.register_plugin(_one_thread_plugin(), name="isu-bench-one-thread")
        return client

    def _announce(self, client, text: str) -> None:
        if self.where.quiet:
            return
        link = None
        with contextlib.suppress(Exception):
            if "dashboard" in client.scheduler_info().get("services", {}):  # only a dashboard that is there
                link = client.dashboard_link
        self.log(f"isu: {text}" + (f"; dashboard {link}" if link else ""))

    # --- work ----------------------------------------------------------------------------------------
    def map(self, fn, items, *, what: str = "tasks") -> list:
        """``[fn(item) for item in items]`` as tasks (see the module notes); ``what`` names them on the progress bar."""
        items = list(items)
        self.tasks_run += len(items)
        with self._bar(len(items), what) as bar:
            if self._now_on_cluster(len(items)):
                return _replay(self._distributed(fn, items, what, bar))
            outcomes = self._serial(fn, items, bar)
            if len(outcomes) < len(items) and outcomes[-1].failure is None:  # the rest pays a local cluster
                outcomes += self._distributed(fn, items[len(outcomes):], what, bar, offset=len(outcomes))
            return _replay(outcomes)

    def _bar(self, total: int, what: str):
        from tqdm import tqdm

        return tqdm(total=total, desc=what, unit="task", file=sys.stderr, leave=False,
                    disable=True if (self.where.quiet or total < 2) else None)  # None: shown on a terminal only

    def _serial(self, fn, items, bar) -> list:
        """The tasks here, in order, up to the first failure; or up to where the rest would pay a local cluster."""
        out, durations = [], []
        for k, item in enumerate(items):
            if self._worth_starting(durations, len(items) - k):
                break
            started = time.perf_counter()
            outcome = _run_task(fn, item)
            durations.append(time.perf_counter() - started)
            out.append(outcome)
            bar.update(1)
            if outcome.failure is not None:  # as a serial loop: nothing after the first failure runs
                break
        return out

    def _distributed(self, fn, items, what, bar, *, offset: int = 0) -> list:
        """The items as Dask tasks of :func:`_run_chunk`, a few per worker (see the module notes), gathered in order."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        client = self.client
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = math.ceil(len(items) / min(len(items), CHUNKS_PER_WORKER * workers))
        starts = list(range(0, len(items), size))
        futures = client.map(_run_chunk, [fn] * len(starts), [items[a : a + size] for a in starts], pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        chunks, first = [None] * len(starts), None
        try:
            for future in as_completed(futures, loop=client.loop):
                k = index[future.key]
                try:
                    chunks[k] = future.result()
                except KilledWorker as exc:
                    where = f"{offset + starts[k] + 1} to {offset + starts[k] + size}"
                    raise IsuError(f"a Dask worker died each time it ran the {what} {where} of {offset + len(items)} "
                                   f"({_reason(exc)}): out of memory on the workers?") from None
                bar.update(len(chunks[k]))
                if chunks[k][-1].failure is not None and (first is None or k < first):
                    first = k
                if first is not None and all(c is not None for c in chunks[:first]):
                    break  # as a serial loop: the first failure in the items' order ends the batch
        finally:
            for f in futures:
                if not f.done():
                    f.cancel()
        return [o for c in chunks[: (len(chunks) if first is None else first + 1)] for o in c]


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
