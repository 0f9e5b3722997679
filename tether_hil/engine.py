"""Where batch work runs: in this process, or on a Dask cluster (local or remote).

Every batch tool (``roa``, ``robustness``, ``tune``, ``campaign``) hands its work to
:func:`run_tasks` as a list of tasks, each a picklable tuple of arguments to one top-level
function, and gets the results back in task order, whatever the number of workers and the
order in which they finish: given the seed, the results are the same everywhere.

Settings (:class:`EngineSettings`, from ``--jobs`` and ``--scheduler``):

* ``jobs = 1`` and no scheduler: in this process, one task after the other (debugging);
* ``jobs = N > 1``: a ``dask.distributed.LocalCluster`` of N worker processes;
* ``scheduler = ADDRESS``: a running ``dask.distributed`` scheduler (``jobs`` unused).

Skeleton: only the in-process path is built here; the Dask paths raise ConfigError.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence, TypeVar

from tether_rig.errors import ConfigError

T = TypeVar('T')
Report = Callable[[int, int], None]  # (tasks done, tasks in all)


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


def run_tasks(fn: Callable[..., T], tasks: Sequence[tuple[Any, ...]], settings: EngineSettings,
              report: Optional[Report] = None) -> list[T]:
    """``[fn(*task) for task in tasks]``, run where ``settings`` says, in task order."""
    if not settings.in_process:
        raise ConfigError('only --jobs 1 is built yet')
    results = []
    for done, task in enumerate(tasks, start=1):
        results.append(fn(*task))
        if report is not None:
            report(done, len(tasks))
    return results
