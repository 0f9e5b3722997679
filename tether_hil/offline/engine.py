"""Where batch work runs: in this process, or on a Dask cluster (local or remote).

Every batch tool (``roa``, ``robustness``, ``tune``, ``campaign``) hands its work to
:func:`run_tasks` (or :meth:`Engine.run`, to keep one cluster for several calls) as a list
of tasks, each a picklable tuple of arguments to one top-level function of a core module,
and gets the results back in task order, whatever the number of workers and the order in
which they finish. A task carries its own data and seeds (no global state is read on the
worker) and the tools split their work into tasks by its size alone (:func:`split`), never
by the number of workers, so given the seed the results are the same everywhere.

Settings (:class:`EngineSettings`, from ``--jobs`` and ``--scheduler``):

* ``jobs = 1`` and no scheduler: in this process, one task after the other (debugging);
* ``jobs = N > 1``: a ``dask.distributed.LocalCluster`` of N single-threaded worker
  processes on 127.0.0.1, started when the engine opens and closed when it closes; its
  logs are silenced below ERROR, its dashboard served on a free port;
* ``scheduler = ADDRESS``: a running ``dask.distributed`` scheduler (``jobs`` unused). Its
  workers must run this package and numpy at the versions this process runs (checked when
  the engine opens). A scheduler that does not answer within ``CONNECT_TIMEOUT_S``, or has
  no worker within ``WORKER_WAIT_S``, is a ConfigError (exit 2: the address the user gave
  does not lead to a cluster; nothing has run). A TCP address is probed first
  (:func:`probe`: the handshake's first bytes within ``HANDSHAKE_S``), so a listener that
  stays silent, or an HTTP server, is refused in one line at once; whatever else
  distributed raises on connecting is a ConfigError too.

Failures: a ConfigError or RuntimeError raised by a task reaches the caller as itself (the
first one to arrive; the other tasks are cancelled), exactly as in this process. A worker
lost mid-task (killed, out of memory) costs only time: the scheduler runs its tasks again
elsewhere (``distributed.scheduler.allowed-failures`` times, 3 by default and here) and,
tasks being deterministic, the results are the same. Any other exception raised by a task
is retried ``RETRIES`` times (``retries`` of ``Client.submit``) before it reaches the caller
with its traceback. A cluster left with no worker for ``WORKER_WAIT_S``, or a scheduler
that goes away, is a RuntimeError (exit 3), never a hang.
"""
from __future__ import annotations

import logging
import math
import shutil
import socket
import struct
import tempfile
import time
import uuid
from concurrent.futures import CancelledError
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from typing import Any, Callable, Optional, Sequence, TypeVar

import numpy as np

from tether_rig.errors import ConfigError, RunError, TetherHilError, shorten

T = TypeVar('T')
Report = Callable[[int, int], None]  # (tasks done, tasks in all)
Say = Callable[[str], None]  # one line of news for the terminal

CONNECT_TIMEOUT_S = 10.0  # [s] for a scheduler to answer
HANDSHAKE_S = 7.0  # [s] for a TCP scheduler's first handshake bytes (probe)
MAX_HANDSHAKE_BYTES = 1 << 20  # a dask handshake is a few hundred bytes
WORKER_WAIT_S = 30.0  # [s] a cluster may stay without a worker
POLL_S = 1.0  # [s] between checks of the cluster while tasks run
RETRIES = 2  # re-runs of a task that raised an exception other than ours
ALLOWED_FAILURES = 3  # workers that may die running one task (LocalCluster's scheduler)
TASK_TRAJECTORIES = 2500  # trajectories per batch task: bench/campaign_scaling.py


@dataclass(frozen=True)
class EngineSettings:
    """Where :func:`run_tasks` runs its tasks."""

    jobs: int = 1  # local worker processes; 1 runs the tasks in this process
    scheduler: Optional[str] = None  # address of a running dask.distributed scheduler

    def __post_init__(self) -> None:
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise ConfigError(f'jobs = {self.jobs!r}: must be an integer >= 1')
        if self.scheduler is not None and not (isinstance(self.scheduler, str)
                                               and self.scheduler.strip()):
            raise ConfigError(f'scheduler = {self.scheduler!r}: must be an address such '
                              'as tcp://127.0.0.1:8786')

    @property
    def in_process(self) -> bool:
        return self.jobs == 1 and self.scheduler is None


def split(n: int, size: int = TASK_TRAJECTORIES) -> list[np.ndarray]:
    """``range(n)`` as ceil(n / size) consecutive index arrays of near-equal length: the
    partition of a batch into tasks, which depends on ``n`` alone (not on the workers)."""
    if n < 1 or size < 1:
        raise ConfigError(f'split({n}, {size}): need n >= 1 and size >= 1')
    return np.array_split(np.arange(n), math.ceil(n / size))


def environment() -> dict[str, str]:
    """Versions that decide a task's result, as a worker reports them."""
    def of(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return 'not installed'
    return {'tether_hil': of('tether_hil'), 'numpy': of('numpy')}


@dataclass(frozen=True)
class _Failed:
    """A task's own error (ConfigError, RuntimeError), carried back as a value so Dask
    neither retries it nor wraps it."""

    error: Exception


def _call(fn: Callable[..., T], task: tuple[Any, ...]) -> Any:
    """What a worker runs: ``fn(*task)``, the project's errors returned as _Failed."""
    try:
        return fn(*task)
    except TetherHilError as err:
        return _Failed(err)


class Engine:
    """Where tasks run, open for several :meth:`run` calls (a context manager).

    ``say`` gets one line when a cluster opens (its workers and dashboard link).
    """

    def __init__(self, settings: EngineSettings, say: Optional[Say] = None) -> None:
        self.settings = settings
        self._say = say or (lambda line: None)
        self._cluster = None
        self._client = None
        self._scratch: Optional[str] = None  # the local cluster's dask-scratch-space
        self.dashboard_link: Optional[str] = None

    @property
    def where(self) -> str:
        """The scheduler's address, 'local cluster' or 'in process'."""
        s = self.settings
        return s.scheduler or ('in process' if s.in_process else 'local cluster')

    @property
    def workers(self) -> int:
        """Worker processes now (1 in process)."""
        if self._client is None:
            return 1
        return len(self._client.scheduler_info(n_workers=-1)['workers'])

    def __enter__(self) -> 'Engine':
        if self.settings.in_process:
            return self
        try:
            if self.settings.scheduler is None:
                self._start_local()
            else:
                self._connect(self.settings.scheduler)
            self._check_workers()
        except BaseException:
            self.close()
            raise
        link = self.dashboard_link and f', dashboard {self.dashboard_link}'
        self._say(f'{self.workers} Dask worker(s) at {self.where}{link or ""}')
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for part in (self._client, self._cluster):
            if part is not None:
                part.close()
        self._client = self._cluster = None
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None

    def _start_local(self) -> None:
        import dask
        from distributed import Client, LocalCluster

        try:
            import bokeh  # noqa: F401  (the dashboard needs it)
            dashboard: Optional[str] = '127.0.0.1:0'
        except ImportError:
            dashboard = None
        self._scratch = tempfile.mkdtemp(prefix='tether_hil_dask.')
        with dask.config.set({'distributed.scheduler.allowed-failures': ALLOWED_FAILURES,
                              'temporary-directory': self._scratch}):
            self._cluster = LocalCluster(
                n_workers=self.settings.jobs, threads_per_worker=1, processes=True,
                host='127.0.0.1', dashboard_address=dashboard, silence_logs=logging.ERROR,
                local_directory=self._scratch)
        self._client = Client(self._cluster, timeout=CONNECT_TIMEOUT_S)
        if dashboard is not None:
            self.dashboard_link = self._cluster.dashboard_link

    def _connect(self, address: str) -> None:
        from distributed import Client

        for name in list(logging.root.manager.loggerDict):  # our lines say what matters
            if name.split('.')[0] == 'distributed':
                logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            probe(address)
            self._client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except OSError as err:
            raise ConfigError(f'scheduler {address}: no dask scheduler answered within '
                              f'{CONNECT_TIMEOUT_S:g} s ({err})') from None
        except (ValueError, TypeError) as err:
            raise ConfigError(f'scheduler {address!r}: not an address such as '
                              f'tcp://127.0.0.1:8786 ({err})') from None
        except Exception as err:  # noqa: BLE001 (whatever distributed makes of a stranger)
            raise ConfigError(f'scheduler {address}: not a dask scheduler '
                              f'({type(err).__name__}: {shorten(str(err))})') from None
        try:
            self._client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            raise ConfigError(f'scheduler {address}: no worker joined within '
                              f'{WORKER_WAIT_S:g} s (start some: dask worker {address})') \
                from None
        if 'dashboard' in self._client.scheduler_info(n_workers=0).get('services', {}):
            link = self._client.dashboard_link  # its HTTP server: a dashboard with bokeh
            self.dashboard_link = link if _answers(link) else None

    def _check_workers(self) -> None:
        """ConfigError unless every worker imports this package at this process's
        versions (else the results could differ, or no task could run)."""
        ours = environment()
        try:
            theirs = self._client.run(environment)
        except Exception as err:  # what a worker raised: it cannot run our tasks
            raise ConfigError(f'{self.where}: a worker cannot import tether_hil '
                              f'({type(err).__name__}: {err}); install it there') from None
        for worker, env in sorted(theirs.items()):
            if env != ours:
                raise ConfigError(f'{self.where}: worker {worker} runs {env}, this process '
                                  f'{ours}: its results could differ; install the same '
                                  'versions there')

    def run(self, fn: Callable[..., T], tasks: Sequence[tuple[Any, ...]],
            report: Optional[Report] = None) -> list[T]:
        """``[fn(*task) for task in tasks]``, run where the settings say, in task order;
        ``report(done, total)`` once before the first (done 0: the clock of an ETA starts)
        and as tasks complete."""
        tasks = list(tasks)
        if report is not None and tasks:
            report(0, len(tasks))
        if self._client is None and not self.settings.in_process:
            raise RuntimeError('Engine.run outside its with block')
        results: list[Any] = [None] * len(tasks)
        if self._client is None:
            for i, task in enumerate(tasks):
                results[i] = _unwrap(_call(fn, task))
                if report is not None:
                    report(i + 1, len(tasks))
            return results
        from distributed import KilledWorker, wait

        run = uuid.uuid4().hex[:8]
        futures = [self._client.submit(_call, fn, task, key=f'{fn.__name__}-{run}-{i}',
                                       retries=RETRIES, pure=False)
                   for i, task in enumerate(tasks)]
        index = {f.key: i for i, f in enumerate(futures)}
        pending, done, lonely_since = set(futures), 0, None
        try:
            while pending:
                if self._client.status not in ('running', 'connecting'):
                    raise RunError(f'{self.where}: lost the Dask scheduler mid-run')
                try:
                    finished, pending = wait(pending, timeout=POLL_S,
                                             return_when='FIRST_COMPLETED')
                except TimeoutError:
                    finished = set()
                except (CancelledError, OSError) as err:  # the scheduler has gone
                    raise RunError(f'{self.where}: lost the Dask scheduler mid-run '
                                   f'({type(err).__name__})') from None
                for future in finished:
                    if future.status not in ('finished', 'error'):
                        raise RunError(f'{self.where}: lost the Dask scheduler mid-run '
                                       f'(task {future.key} {future.status})')
                    try:
                        results[index[future.key]] = _unwrap(future.result())
                    except KilledWorker as err:
                        raise RunError(f'{self.where}: {err}') from None
                    done += 1
                    if report is not None:
                        report(done, len(tasks))
                lonely_since = None if finished else self._watch(lonely_since)
        finally:
            self._client.cancel(list(pending))
        return results

    def _watch(self, lonely_since: Optional[float]) -> Optional[float]:
        """When the cluster first had no worker; RuntimeError after WORKER_WAIT_S."""
        if self.workers:
            return None
        now = time.monotonic()
        if lonely_since is not None and now - lonely_since > WORKER_WAIT_S:
            raise RunError(f'{self.where}: no worker left for {WORKER_WAIT_S:g} s')
        return now if lonely_since is None else lonely_since


def probe(address: str) -> None:
    """The dask handshake's first bytes from a TCP scheduler ``address`` within
    ``HANDSHAKE_S``: a scheduler writes its handshake as soon as it accepts (8 bytes of
    length, then the frames), a silent listener or an HTTP server (which waits for a request)
    does not. OSError if none comes or it is not a dask frame length, ValueError for a
    malformed address; other protocols than tcp are left to distributed."""
    from distributed.comm.addressing import parse_address, parse_host_port

    protocol, location = parse_address(address)
    if protocol != 'tcp':
        return
    host, port = parse_host_port(location)
    deadline = time.monotonic() + HANDSHAKE_S
    with socket.create_connection((host, port), timeout=HANDSHAKE_S) as conn:
        head = b''
        while len(head) < 8:
            conn.settimeout(max(deadline - time.monotonic(), 0.01))
            try:
                more = conn.recv(8 - len(head))
            except socket.timeout:
                raise OSError(f'it accepted but sent no dask handshake in {HANDSHAKE_S:g} s'
                              ) from None
            if not more:
                raise OSError('it closed the connection without a dask handshake')
            head += more
    (length,) = struct.unpack('<Q', head)
    if not 0 < length <= MAX_HANDSHAKE_BYTES:
        raise OSError(f'it answered {head!r}, not a dask handshake')


def _answers(url: str) -> bool:
    """Whether ``url`` serves a page (a scheduler without bokeh has no /status)."""
    from urllib.error import URLError
    from urllib.request import urlopen

    try:
        with urlopen(url, timeout=CONNECT_TIMEOUT_S) as page:
            return page.status == 200
    except (URLError, OSError, ValueError):
        return False


def _unwrap(result: Any) -> Any:
    if isinstance(result, _Failed):
        raise result.error
    return result


def run_tasks(fn: Callable[..., T], tasks: Sequence[tuple[Any, ...]], settings: EngineSettings,
              report: Optional[Report] = None, *, say: Optional[Say] = None) -> list[T]:
    """``[fn(*task) for task in tasks]``, run where ``settings`` say, in task order (a
    cluster, when one is used, opened and closed for this call: see :class:`Engine`)."""
    with Engine(settings, say) as engine:
        return engine.run(fn, tasks, report)
