"""Running a campaign on Dask.

:func:`run_campaign` sends each run as one task to a ``dask.distributed`` cluster (a
``LocalCluster`` of worker processes, or the scheduler of a running cluster). A task returns
one row of metrics (:func:`execute`); the client appends it to ``table.csv`` as it arrives and
syncs the file, so an interrupted campaign keeps every finished run and ``resume`` runs only
the missing ones. A run that diverges or raises is a row with its status and message. A task
whose worker is lost is retried by Dask (``retries``), and a run that still fails to come back
gets no row: the next ``resume`` runs it. :class:`CampaignOutcome` says what a call did.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write_text
from .spec import METRIC_COLUMNS, CampaignSpec, _fail, expand, load_campaign, scenario_of, validate
from .table import TABLE, _columns, _describe, _row_metrics, _Table, read_table

__all__ = ["execute", "run_campaign", "CampaignOutcome"]


# ---------------------------------------------------------------------------- one task
def execute(task: dict) -> dict:
    """Run one campaign task and return its row (the Dask task; never raises for the run's
    own failures: a diverged run has status ``diverged``, an exception status ``error``)."""
    import logging

    from ..closed_loop import simulate
    from ..scenario import scenario_from_dict

    # a diverged run is a row with its message; the loop's warning would only repeat it
    logging.getLogger("ftpf.closed_loop").setLevel(logging.ERROR)
    t0 = time.perf_counter()
    row = {"run_id": task["run_id"], "index": task["index"], "status": "error", "message": "",
           "worker": f"{os.uname().nodename}:{os.getpid()}"}
    row.update({c: math.nan for c in METRIC_COLUMNS})
    try:
        scenario = scenario_from_dict(task["scenario"])
        result = simulate(scenario)
        if task.get("save"):
            result.save(task["save"])
        row.update(_row_metrics(result, scenario, task["settle"], task["post_delay"]))
        row["status"] = "ok" if result.success else "diverged"
        row["message"] = result.message
    except Exception as exc:  # a run's failure is a row, not a lost campaign
        row["message"] = f"{type(exc).__name__}: {exc}"
    row["wall_s"] = time.perf_counter() - t0
    return row


# ---------------------------------------------------------------------------- running
@dataclass
class CampaignOutcome:
    """What :func:`run_campaign` did."""

    out: Path
    total: int                     # runs in the campaign
    done_before: int               # rows found in the table when resuming
    ran: int = 0                   # rows added by this call
    lost: list = field(default_factory=list)  # run ids whose task never came back
    wall_s: float = 0.0            # from the first submission to the last row
    workers: int = 0
    interrupted: bool = False

    @property
    def complete(self) -> bool:
        return not self.lost and not self.interrupted and self.done_before + self.ran == self.total


def _client(workers: int, scheduler: str | None):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        _fail("dask.distributed is not installed", "ftpf campaign", "pip install 'dask[distributed]'")
    import logging

    # Dask's own INFO lines only with ftpf -v (the root logger's level)
    logging.getLogger("distributed").setLevel(logging.getLogger().getEffectiveLevel())
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            _fail(f"cannot reach the Dask scheduler ({exc})", scheduler,
                  "start it with `dask scheduler` and give its tcp://HOST:PORT address")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        _fail(f"workers = {workers!r} must be an integer >= 1", "ftpf campaign", "e.g. --workers 2")
    try:  # the scheduler's HTTP server on a free port: two campaigns never collide
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.WARNING)
    except RuntimeError as exc:
        _fail(f"the local Dask cluster did not start ({exc})", "ftpf campaign",
              "from a script, call run_campaign under `if __name__ == '__main__':` (Dask starts "
              "its workers by re-importing the main module)")
    return Client(cluster), cluster


def run_campaign(campaign: CampaignSpec | str | Path, out, *, workers: int = 2,
                 scheduler: str | None = None, resume: bool = False, progress: bool | None = None,
                 retries: int = 2, limit: int | None = None) -> CampaignOutcome:
    """Run a campaign into the folder ``out`` (``table.csv``, ``campaign.json``, ``results/``).

    Parameters
    ----------
    campaign : CampaignSpec or path
    out : path
        The output folder. Without ``resume`` it must not hold a table yet.
    workers : int
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``).
    resume : bool
        Keep the rows already in the table and run only the missing runs.
    progress : bool, optional
        A tqdm bar (default: when stderr is a terminal).
    retries : int
        Dask retries of a task whose worker died.
    limit : int, optional
        Run at most this many of the missing runs (then stop, as if interrupted).
    """
    if not isinstance(campaign, CampaignSpec):
        campaign = load_campaign(campaign)
    out = Path(out)
    runs = expand(campaign)
    validate(campaign, runs)
    columns = _columns(campaign)
    table_path = out / TABLE
    if table_path.exists() and not resume:
        _fail("the folder already holds a campaign table", str(out),
              "add --resume to run only the missing runs, or give another --out")
    ids = {r.run_id for r in runs}
    done = {row["run_id"] for row in read_table(table_path) if row.get("run_id") in ids}
    todo = [r for r in runs if r.run_id not in done]
    if limit is not None:
        todo = todo[:max(0, int(limit))]
    atomic_write_text(out / "campaign.json", json.dumps({
        "name": campaign.name, "source": campaign.source, "description": campaign.description,
        "sampling": campaign.sampling, "axes": [a.key for a in campaign.axes],
        "heatmap": list(campaign.heatmap), "metric": campaign.metric,
        "settle": campaign.settle, "post_delay": campaign.post_delay,
        "runs": {r.run_id: dict(r.overrides) for r in runs}}, indent=1, default=str))
    outcome = CampaignOutcome(out=out, total=len(runs), done_before=len(done))
    table = _Table(table_path, columns)
    try:
        if todo:
            _submit_all(campaign, todo, out, table, outcome, workers, scheduler, progress, retries)
    finally:
        table.close()
    return outcome


def _submit_all(campaign, todo, out, table, outcome, workers, scheduler, progress, retries):
    from dask.distributed import as_completed

    from ..scenario import scenario_to_dict

    cells = {}
    tasks = []
    for run in todo:
        scenario = scenario_of(run, campaign.source)
        cells[run.run_id] = _describe(run, scenario)
        tasks.append({"run_id": run.run_id, "index": run.index, "scenario": scenario_to_dict(scenario),
                      "settle": campaign.settle, "post_delay": campaign.post_delay,
                      "save": str((out / "results" / f"{run.run_id}.npz").resolve())
                      if campaign.save_results else None})
    client, cluster = _client(workers, scheduler)
    bar = None
    try:
        outcome.workers = len(client.scheduler_info().get("workers", {}))
        if progress is None:
            progress = sys.stderr.isatty()
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), desc=campaign.name, unit="run")
        t0 = time.perf_counter()
        futures = [client.submit(execute, task, key=f"ftpf-run-{task['run_id']}-{os.getpid()}-{time.time_ns()}",
                                 pure=False, retries=retries) for task in tasks]
        by_key = {f.key: task["run_id"] for f, task in zip(futures, tasks)}
        try:
            for future in as_completed(futures):
                run_id = by_key[future.key]
                try:
                    row = future.result()
                except Exception:  # the task itself never raises: its worker was lost too often
                    outcome.lost.append(run_id)
                    continue
                table.append({**row, **cells[run_id]})
                outcome.ran += 1
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt:
            outcome.interrupted = True
        outcome.wall_s = time.perf_counter() - t0
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
