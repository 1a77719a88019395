"""Running a campaign on Dask.

:func:`run_campaign` sends each run as one task to a ``dask.distributed`` cluster (a
``LocalCluster`` of worker processes, or the scheduler of a running cluster). A task returns
one row of metrics (:func:`execute`); the client appends it to ``table.csv`` as it arrives and
syncs the file, so an interrupted campaign keeps every finished run and ``resume`` runs only
the missing ones. A run that diverges or raises is a row with its status and message. A task
whose worker is lost is retried by Dask (``retries``), and a run that still fails to come back
gets no row: the next ``resume`` runs it. When the call ends (also when interrupted) the
table is rewritten as ``table.npz`` (:func:`~ftpf.campaign.table.write_npz`).
:class:`CampaignOutcome` says what a call did.

A local cluster's scheduler, its workers and their nannies listen on 127.0.0.1 only, and so
does its dashboard (on a free port) unless ``dashboard_address`` names another address. A
running scheduler (``scheduler``) is reached with Dask's own security settings: a
``tls://`` address takes them from Dask's configuration (``distributed.comm.tls.ca-file``,
``.client.cert``, ``.client.key``; environment variables ``DASK_DISTRIBUTED__COMM__TLS__...``
or ``~/.config/dask/*.yaml``), checked before connecting. Unless ``progress``
is off, the call says at its start how many runs it runs on how many workers and where the
Dask dashboard is (or that there is none: the dashboard needs bokeh), then shows its progress
(:class:`_Progress`): a tqdm bar on a terminal, else a plain line every 5 % of the runs (every
run when there are at most 20), each with the runs done, the elapsed time, an estimate of the
time left and the diverged and failed runs so far, all on stderr.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write_text
from .._net import LOOPBACK
from ..scenario import scenario_from_dict, scenario_to_dict
from .spec import (
    METRIC_COLUMNS,
    CampaignSpec,
    _fail,
    expand,
    load_campaign,
    scenario_of,
    validate,
)
from .table import (
    TABLE,
    _columns,
    _describe,
    _row_metrics,
    _Table,
    diagnosis_metrics,
    read_table,
    write_npz,
)

__all__ = ["execute", "run_campaign", "CampaignOutcome"]


# ---------------------------------------------------------------------------- one task
def execute(task: dict) -> dict:
    """Run one campaign task and return its row (the Dask task; never raises for the run's
    own failures: a diverged run has status ``diverged``, an exception status ``error``)."""
    # deferred: the kernels load in the workers that run, not in the driver
    from ..closed_loop import simulate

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
        if task.get("diagnose"):
            row.update(diagnosis_metrics(result, scenario, task.get("calibration")))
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
    dashboard: str = ""            # the Dask dashboard's URL ("" when there is none)
    diverged: int = 0              # rows of this call with status diverged
    errors: int = 0                # rows of this call with status error

    @property
    def complete(self) -> bool:
        return not self.lost and not self.interrupted and self.done_before + self.ran == self.total


#: Where a LocalCluster's dashboard listens: this machine only (not 0.0.0.0), a free port.
LOCAL_DASHBOARD = "127.0.0.1:0"


def _bokeh_requirement() -> str:
    try:
        from distributed.versions import BOKEH_REQUIREMENT
    except ImportError:  # pragma: no cover - older distributed
        return "bokeh>=3.1"
    return BOKEH_REQUIREMENT


def _has_bokeh() -> bool:
    try:
        import distributed.dashboard.scheduler  # noqa: F401
    except ImportError:
        return False
    return True


def _probe_dashboard(link: str) -> str:
    """What a running scheduler serves at its dashboard link: "ok", "no-bokeh" (its page asking
    for bokeh), "none" (404: started with --no-dashboard) or why it could not be asked."""
    import urllib.error
    import urllib.request

    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # the scheduler itself, no proxy
    try:
        with opener.open(link, timeout=3) as response:
            page = response.read(4000).decode(errors="replace")
    except urllib.error.HTTPError as exc:
        return "none" if exc.code == 404 else f"HTTP {exc.code}"
    except (OSError, ValueError) as exc:
        return str(getattr(exc, "reason", exc))
    return "no-bokeh" if "needs bokeh" in page else "ok"


def _local_link(port: int, dashboard_address: str) -> str:
    """The link of a local cluster's dashboard listening on ``dashboard_address`` (HOST:PORT)
    at ``port``: on HOST (a wildcard one, 0.0.0.0, as 127.0.0.1), formatted by Dask's
    ``distributed.dashboard.link`` template. Dask's own link (``client.dashboard_link``, and its
    log line "dashboard at:") names the scheduler's host, 127.0.0.1, wherever the dashboard
    listens: no page is there when ``--dashboard-address`` names another address."""
    from distributed.utils import format_dashboard_link

    host = dashboard_address.rsplit(":", 1)[0]
    return format_dashboard_link({"0.0.0.0": LOOPBACK, "": LOOPBACK}.get(host, host), port)


class _WithoutDashboardLine(logging.Filter):
    """Drops the "dashboard at: LINK" line a local cluster's scheduler logs (with ``ftpf -v``):
    its LINK names the scheduler's host, not the dashboard's (:func:`_local_link`), and it is
    logged even where the dashboard is not available (no bokeh); ftpf's own line says where the
    dashboard is, or why there is none."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args if isinstance(record.args, tuple) else ()
        return not (args[:1] == ("dashboard",) and str(record.msg).strip().startswith("%11s at:"))


_WITHOUT_DASHBOARD_LINE = _WithoutDashboardLine()


def _dashboard(client, cluster, dashboard_address: str | None = None) -> tuple[str, str]:
    """(URL, line): the Dask dashboard's address ("" when there is none) and the one line
    saying where it is, or why there is none (a LocalCluster's scheduler runs in this process,
    so bokeh is looked for here, and its dashboard listens on ``dashboard_address``; a running
    scheduler is asked over HTTP)."""
    try:
        services = client.scheduler_info().get("services", {})
        link = (client.dashboard_link or "") if "dashboard" in services else ""
        if link and cluster is not None:
            link = _local_link(int(services["dashboard"]), dashboard_address or LOCAL_DASHBOARD)
    except Exception:  # noqa: BLE001 - the line is information only
        link = ""
    if not link:
        return "", "Dask dashboard: none (the scheduler serves no HTTP)"
    state = ("ok" if _has_bokeh() else "no-bokeh") if cluster is not None else _probe_dashboard(link)
    if state == "ok":
        return link, f"Dask dashboard: {link}"
    if state == "no-bokeh":
        where = "" if cluster is not None else " where the scheduler runs"
        return "", (f"Dask dashboard: not available, bokeh is not installed{where} "
                    f"(pip install '{_bokeh_requirement()}' for one)")
    if state == "none":
        return "", "Dask dashboard: none (the scheduler was started without one)"
    return link, f"Dask dashboard: {link} (not reachable from here: {state})"


#: Dask's TLS settings a client reads (under ``distributed.comm.tls.``), and their environment variables.
TLS_SETTINGS = {"ca-file": "DASK_DISTRIBUTED__COMM__TLS__CA_FILE",
                "client.cert": "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT",
                "client.key": "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY"}


def _check_tls(scheduler: str) -> None:
    """Fail with a hint unless Dask's configuration holds the client's TLS settings for a
    ``tls://`` scheduler (Dask's TLS is mutual: a CA file and a client certificate, its key in
    ``client.key`` or in the certificate's file), each a file (or PEM text)."""
    import dask

    hint = ("set " + ", ".join(TLS_SETTINGS.values()) + " (or distributed.comm.tls in ~/.config/dask/*.yaml; "
            "docs/campaigns.md)")
    values = {key: dask.config.get(f"distributed.comm.tls.{key}", None) for key in TLS_SETTINGS}
    if not values["ca-file"] or not values["client.cert"]:
        _fail("a tls:// scheduler needs Dask's TLS settings: distributed.comm.tls.ca-file and "
              "distributed.comm.tls.client.cert are not both set", scheduler, hint)
    for key, value in values.items():
        if value and "\n" not in value and not Path(value).is_file():
            _fail(f"distributed.comm.tls.{key} = {value} is not a file", scheduler, hint)


def _client(workers: int, scheduler: str | None, dashboard_address: str | None = None):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        _fail("dask.distributed is not installed", "ftpf campaign", "pip install 'dask[distributed]'")
    # Dask's own INFO lines only with ftpf -v (the root logger's level)
    logging.getLogger("distributed").setLevel(logging.getLogger().getEffectiveLevel())
    if scheduler:
        import dask

        tls = scheduler.startswith("tls://")
        if tls and not dask.config.get("distributed.client.security-loader", None):
            _check_tls(scheduler)
        try:  # Client() builds its Security from Dask's configuration (distributed.comm.*)
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, RuntimeError) as exc:  # RuntimeError: "encryption required by Dask ..."
            _fail(f"cannot reach the Dask scheduler ({exc})", scheduler,
                  "check Dask's TLS settings (distributed.comm.tls.*: docs/campaigns.md)" if tls else
                  "start it with `dask scheduler` and give its tcp://HOST:PORT address (tls://HOST:PORT with "
                  "Dask's TLS settings)")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        _fail(f"workers = {workers!r} must be an integer >= 1", "ftpf campaign", "e.g. --workers 2")
    logging.getLogger("distributed.scheduler").addFilter(_WITHOUT_DASHBOARD_LINE)  # once: the same filter
    try:  # the scheduler, workers, nannies and dashboard on this machine only, on free ports (two campaigns
        # never collide); the dashboard elsewhere only when asked (ftpf campaign --dashboard-address)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=dashboard_address or LOCAL_DASHBOARD,
                               silence_logs=logging.WARNING)
    except RuntimeError as exc:
        _fail(f"the local Dask cluster did not start ({exc})", "ftpf campaign",
              "from a script, call run_campaign under `if __name__ == '__main__':` (Dask starts "
              "its workers by re-importing the main module)")
    return Client(cluster), cluster


def run_campaign(campaign: CampaignSpec | str | Path, out, *, workers: int = 2,
                 scheduler: str | None = None, dashboard_address: str | None = None, resume: bool = False,
                 progress: bool | None = None, retries: int = 2, limit: int | None = None) -> CampaignOutcome:
    """Run a campaign into the folder ``out`` (``table.csv``, ``table.npz``, ``campaign.json``,
    ``results/``).

    Parameters
    ----------
    campaign : CampaignSpec or path
    out : path
        The output folder. Without ``resume`` it must not hold a table yet.
    workers : int
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``, or ``tls://host:port`` with
        Dask's TLS settings in its configuration: ``dask.config.set`` from Python).
    dashboard_address : str, optional
        ``HOST:PORT`` of the LocalCluster's dashboard (default ``127.0.0.1:0``: this machine
        only, a free port); not with ``scheduler`` (a running cluster's dashboard is its own).
    resume : bool
        Keep the rows already in the table and run only the missing runs.
    progress : bool or {"bar", "lines"}, optional
        What the call prints on stderr: None (default) a start line (runs, workers, the Dask
        dashboard's URL) and a tqdm bar on a terminal, plain progress lines otherwise; True or
        "bar" the same with the tqdm bar always; "lines" with plain lines always; False nothing.
    retries : int
        Dask retries of a task whose worker died.
    limit : int, optional
        Run at most this many of the missing runs (then stop, as if interrupted).
    """
    mode = _progress_mode(progress)
    if not scheduler and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        _fail(f"workers = {workers!r} must be an integer >= 1", "ftpf campaign", "e.g. --workers 2")  # before any file
    if scheduler and dashboard_address:
        _fail("the dashboard address is the local cluster's; a running scheduler serves its own dashboard",
              scheduler, "drop --dashboard-address (start the scheduler with `dask scheduler --dashboard-address`)")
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
        "settle": campaign.settle, "post_delay": campaign.post_delay, "diagnose": campaign.diagnose,
        "calibration": campaign.calibration,
        "runs": {r.run_id: dict(r.overrides) for r in runs}}, indent=1, default=str))
    outcome = CampaignOutcome(out=out, total=len(runs), done_before=len(done))
    table = _Table(table_path, columns)
    try:
        if todo:
            _submit_all(campaign, todo, out, table, outcome, workers, scheduler, dashboard_address, mode, retries)
        elif mode:
            print(f"{campaign.name}: every one of the {len(runs)} runs is in {table_path}", file=sys.stderr)
    finally:
        table.close()
    write_npz(table_path)
    return outcome


def _progress_mode(progress) -> str | None:
    if progress is None:
        return "bar" if sys.stderr.isatty() else "lines"
    if progress is True or progress == "bar":
        return "bar"
    if progress == "lines":
        return "lines"
    if progress is False:
        return None
    _fail(f"progress = {progress!r} is not valid", "run_campaign", 'None, True, False, "bar" or "lines"')


def _seconds(s: float) -> str:
    s = max(0.0, s)
    if s < 60:
        return f"{s:.1f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


class _Progress:
    """The progress of a campaign on stderr: a tqdm bar (``mode`` "bar"), plain lines every
    5 % of the runs (``"lines"``, at most 20 lines and the last one), or nothing (None)."""

    def __init__(self, mode: str | None, name: str, total: int):
        self.mode, self.name, self.total = mode, name, total
        self.done = self.diverged = self.errors = self.lost = 0
        self.step = max(1, math.ceil(total / 20))
        self.printed = 0
        self.t0 = time.perf_counter()
        self.bar = None

    def say(self, line: str) -> None:
        if self.mode:
            print(line, file=sys.stderr, flush=True)

    def start(self) -> None:
        self.t0 = time.perf_counter()
        if self.mode == "bar":
            from tqdm import tqdm

            try:  # a terminal that reports no size (0 x 0, e.g. under `script`) would hide the bar
                size = os.get_terminal_size(sys.stderr.fileno())
                known = size.columns >= 20 and size.lines >= 2
            except (OSError, ValueError, AttributeError):
                known = False
            shape = {} if known else {"ncols": 100, "nrows": 50}
            self.bar = tqdm(total=self.total, desc=self.name, unit="run", file=sys.stderr, disable=False, **shape)

    def _counts(self) -> str:
        text = f"{self.diverged} diverged, {self.errors} error"
        return text + (f", {self.lost} lost" if self.lost else "")

    def update(self, status: str | None) -> None:
        """One run finished with this status (None: its task was lost)."""
        self.done += 1
        if status is None:
            self.lost += 1
        elif status == "diverged":
            self.diverged += 1
        elif status != "ok":
            self.errors += 1
        if self.bar is not None:
            self.bar.set_postfix_str(self._counts(), refresh=False)
            self.bar.update(1)
        elif self.mode == "lines" and (self.done % self.step == 0 or self.done == self.total):
            self._line()

    def _line(self) -> None:
        elapsed = time.perf_counter() - self.t0
        left = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        eta = "" if self.done == self.total or not math.isfinite(left) else f", about {_seconds(left)} left"
        self.say(f"{self.name}: {self.done}/{self.total} runs ({self.done / self.total:.0%}), "
                 f"{_seconds(elapsed)} elapsed{eta}, {self._counts()}")
        self.printed = self.done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        elif self.mode == "lines" and self.done and self.printed != self.done:
            self._line()  # where an interrupted campaign stopped


def _submit_all(campaign, todo, out, table, outcome, workers, scheduler, dashboard_address, mode, retries):
    from dask.distributed import as_completed


    cells = {}
    tasks = []
    calibration = None  # the thresholds travel with each task, so that a remote worker needs no file
    if campaign.calibration:
        from ..analysis.diagnosis import load_calibration

        calibration = load_calibration(campaign.calibration).to_dict()
    for run in todo:
        scenario = scenario_of(run, campaign.source)
        cells[run.run_id] = _describe(run, scenario)
        tasks.append({"run_id": run.run_id, "index": run.index, "scenario": scenario_to_dict(scenario),
                      "settle": campaign.settle, "post_delay": campaign.post_delay, "diagnose": campaign.diagnose,
                      "calibration": calibration, "save": str((out / "results" / f"{run.run_id}.npz").resolve())
                      if campaign.save_results else None})
    client, cluster = _client(workers, scheduler, dashboard_address)
    progress = _Progress(mode, campaign.name, len(tasks))
    try:
        outcome.workers = len(client.scheduler_info().get("workers", {}))
        outcome.dashboard, line = _dashboard(client, cluster, dashboard_address)
        where = f"the scheduler {scheduler}" if scheduler else "a local cluster"
        before = f" ({outcome.done_before} already in the table)" if outcome.done_before else ""
        progress.say(f"{campaign.name}: {len(tasks)} of {outcome.total} runs{before} on {outcome.workers} "
                     f"worker(s) of {where}, rows in {table.path}")
        progress.say(line)
        progress.start()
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
                    progress.update(None)
                    continue
                table.append({**row, **cells[run_id]})
                outcome.ran += 1
                outcome.diverged += row.get("status") == "diverged"
                outcome.errors += row.get("status") == "error"
                progress.update(row.get("status"))
        except KeyboardInterrupt:
            outcome.interrupted = True
        outcome.wall_s = time.perf_counter() - t0
    finally:
        progress.close()
        client.close()
        if cluster is not None:
            cluster.close()
