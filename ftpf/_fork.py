"""Independent jobs (functions of no argument) on forked processes: the figure set of a run
and its reports' diagnoses. Forked children inherit the parent's runs and imports, so nothing
but the jobs' return values is copied (pickled back)."""

from __future__ import annotations

import multiprocessing
import os

__all__ = ["fork_map", "workers", "MAX_WORKERS"]

#: processes at most (matplotlib draws on one core, a figure costs about 0.3 s and a run's
#: diagnosis about half a second)
MAX_WORKERS = 4
_JOBS: list = []


def _job(i: int):
    return _JOBS[i]()


class _Returning:
    """A job that returns its exception instead of raising it."""

    def __init__(self, job):
        self.job = job

    def __call__(self):
        try:
            return self.job()
        except Exception as exc:  # noqa: BLE001 - handed back to the caller, who decides
            return exc


def workers(jobs: list) -> int:
    """The processes for ``jobs``: one per core up to :data:`MAX_WORKERS` and the jobs."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return min(len(jobs), MAX_WORKERS, cores)


def fork_map(jobs: list, *, return_exceptions: bool = False) -> list:
    """The return values of ``jobs``, in order: on forked processes (:func:`workers` of them),
    where the system forks and there is more than one core; one after the other elsewhere.
    Put the longest jobs first: they are handed out in order, one at a time. With
    ``return_exceptions`` a job that raises gives its exception as its value, and the others
    still run."""
    global _JOBS
    if return_exceptions:
        jobs = [_Returning(job) for job in jobs]
    count = workers(jobs)
    if count < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [job() for job in jobs]
    _JOBS = jobs
    try:
        with multiprocessing.get_context("fork").Pool(count) as pool:
            return pool.map(_job, range(len(jobs)), chunksize=1)
    finally:
        _JOBS = []
