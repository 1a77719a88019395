"""The campaign file: its schema, its runs and checking them.

A campaign file (TOML, see ``docs/campaigns.md``) names a base scenario, fixed overrides
(``[set]``), the axes to sweep (``[axes]``, each a dotted scenario key with a list of values
or a range) and the seeds; :func:`load_campaign` / :func:`campaign_from_dict` read it into a
:class:`CampaignSpec` and :func:`expand` turns it into :class:`Run` s, full factorial or
sampled at random from a seed. Every run is checked before anything runs (:func:`validate`):
an unknown key or a bad value fails naming the field and the axis value. :func:`scenario_of`
is the resolved scenario of a run, :func:`label` an axis value as a table cell.

Special axis keys besides the scenario's dotted keys:

* ``scenario``: the base scenario itself (shipped names or files), e.g. one axis over robots;
* ``faults``: a list of fault tables or of lists of fault tables (several faults at once);
  an empty list ``[]`` is a fault-free run (the hours a false-alarm rate is counted over);
* ``faults.FIELD``: sets ``FIELD`` (``joint``, ``onset``, ``value``, ...) on every fault of
  the run; a fault-free run has none to set, so it is run once, not once per value;
* ``controller``: tables of ``[controller]`` keys set together, e.g.
  ``[{kind = "adp", mode = "ftc"}, {kind = "baseline"}]`` (one axis over controllers, without
  the baseline repeated for every ADP mode);
* ``environment``: tables of ``[environment]`` keys set together, e.g. the contact models
  ``[{contact = "unilateral"}, {contact = "compliant", stiffness = 1e4}]`` (no stiffness
  repeated for the rigid models);
* the seeds (top-level ``seeds``) set ``simulation.seed``, which draws the measurement noise,
  the initial offset and the nominal-model error (``[noise]``, :mod:`ftpf.run.noise`).

The metric columns live here too (``report.metric`` must name one of them); the rest of the
results table is :mod:`ftpf.campaign.table`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import read_toml
from ..errors import CampaignError, FtpfError
from ..scenario import (
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    with_overrides,
)

__all__ = ["CampaignSpec", "Axis", "Run", "load_campaign", "campaign_from_dict", "expand", "validate",
           "scenario_of", "label", "METRIC_COLUMNS", "METRIC_UNITS", "TOP_KEYS", "REPORT_KEYS", "SAMPLING"]

TOP_KEYS = ("name", "description", "base", "sampling", "samples", "sampling_seed", "seeds",
            "save_results", "diagnose", "calibration", "settle", "post_delay", "set", "axes", "points", "report")
REPORT_KEYS = ("heatmap", "metric")
SAMPLING = ("factorial", "random", "list")

#: Metric columns of every row (max over joints / contact rows / faulty joints), see
#: docs/campaigns.md. Pre-fault window [settle, onset], post-fault [onset + post_delay, end]
#: (campaign keys, default 5 s and 1 s); without a fault the "pre" window is [settle, end] and
#: the post columns are empty.
METRIC_COLUMNS = ("joint_rms_pre", "joint_max_pre", "joint_rms_post", "joint_max_post",
                  "force_rms_pre", "force_max_pre", "force_rms_post", "force_max_post", "force_overshoot",
                  "fault_rms_error", "fault_lock_time", "peak_torque", "max_abs_phi", "sim_time",
                  "separations", "impacts", "no_push_time")

#: The unit of each metric column (``ftpf.analysis.metrics``): joint errors in rad, contact-force errors
#: in N (the constraint multiplier's units: N for a normalised Phi), the fault estimate and
#: torques in N·m, times in s, the constraint violation in m (Phi's units for a distance).
METRIC_UNITS = {"joint_rms_pre": "rad", "joint_max_pre": "rad", "joint_rms_post": "rad", "joint_max_post": "rad",
                "force_rms_pre": "N", "force_max_pre": "N", "force_rms_post": "N", "force_max_post": "N",
                "force_overshoot": "", "fault_rms_error": "N·m", "fault_lock_time": "s", "peak_torque": "N·m", "max_abs_phi": "m",
                "sim_time": "s", "separations": "", "impacts": "", "no_push_time": "s"}


#: the axes whose values are tables of a scenario section's keys, set together (and an example)
TABLE_AXES = {"controller": '{kind = "adp", mode = "ftc"}', "environment": '{contact = "compliant", stiffness = 1e4}',
              "noise": '{q = 1e-4, v = 1e-3, f_c = 0.02}', "sensor": '{bias = 0.5, delay = 1}'}


def _fail(what: str, where: str, hint: str):
    raise CampaignError(what, where=where, hint=hint)


# ---------------------------------------------------------------------------- the file
@dataclass(frozen=True)
class Axis:
    """One swept key: explicit ``values``, or a range [low, high] (``num`` points, linear or
    log spaced, in a factorial campaign; uniform or log-uniform draws in a random one)."""

    key: str
    values: tuple = ()
    low: float | None = None
    high: float | None = None
    num: int = 0
    log: bool = False

    @property
    def is_range(self) -> bool:
        return self.low is not None

    def grid(self) -> tuple:
        """The values of a factorial campaign."""
        if not self.is_range:
            return self.values
        if self.log:
            return tuple(float(v) for v in np.geomspace(self.low, self.high, self.num))
        return tuple(float(v) for v in np.linspace(self.low, self.high, self.num))

    def draw(self, rng: np.random.Generator):
        """One value of a random campaign."""
        if not self.is_range:
            return self.values[int(rng.integers(len(self.values)))]
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign file (see the module docstring and docs/campaigns.md)."""

    name: str
    base: str = ""                  # scenario name or file ("" when an axis 'scenario' gives it)
    sampling: str = "factorial"     # factorial | random
    samples: int = 0                # random: number of sampled points (each run for every seed)
    sampling_seed: int = 0          # random: seed of the sampling
    seeds: tuple = (0,)             # simulation.seed values, crossed with every point
    save_results: bool = False      # keep every run's Result as OUT/results/RUN_ID.npz
    diagnose: bool = False          # diagnose every run (ftpf.diagnose): the diag_* columns and the report's section
    calibration: str = ""           # with diagnose: the thresholds of ftpf diagnose --calibrate (a file; "" uncalibrated)
    settle: float = 5.0             # s, errors are measured from here (the start-up transient is left out)
    post_delay: float = 1.0         # s, the post-fault window starts this long after the onset
    fixed: tuple = ()               # ((dotted key, value), ...) from [set]
    axes: tuple = ()                # Axis, in file order
    heatmap: tuple = ()             # two axis keys for the heat map
    metric: str = "joint_max_post"  # the metric of the heat map and the box plots
    description: str = ""
    source: str = ""                # the file it was read from
    points: tuple = ()              # sampling = "list": the points, each a tuple of values in axis order


def _axis(key: str, raw, where: str) -> Axis:
    if isinstance(raw, dict):
        unknown = sorted(set(raw) - {"range", "num", "log"})
        if unknown or "range" not in raw:
            _fail(f"axis '{key}' = {raw!r}: a table needs 'range' (and 'num', 'log')", where,
                  'write a list of values, or {range = [low, high], num = 5}')
        lo_hi = raw["range"]
        if (not isinstance(lo_hi, list) or len(lo_hi) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in lo_hi)):
            _fail(f"axis '{key}': range = {lo_hi!r} must be two numbers [low, high]", where,
                  "e.g. range = [2.0, 10.0]")
        low, high = float(lo_hi[0]), float(lo_hi[1])
        log = raw.get("log", False)
        if not isinstance(log, bool):
            _fail(f"axis '{key}': log = {log!r} must be true or false", where, "log = true for log spacing")
        if not (math.isfinite(low) and math.isfinite(high) and low < high) or (log and low <= 0):
            _fail(f"axis '{key}': range [{low:g}, {high:g}] must have low < high"
                  + (" and low > 0 (log)" if log else ""), where, "e.g. range = [2.0, 10.0]")
        num = raw.get("num", 0)
        if isinstance(num, bool) or not isinstance(num, int) or num < 0 or num == 1:
            _fail(f"axis '{key}': num = {num!r} must be an integer >= 2", where,
                  "the number of grid points of a factorial campaign")
        return Axis(key, low=low, high=high, num=num, log=log)
    if not isinstance(raw, list) or not raw:
        _fail(f"axis '{key}' = {raw!r} must be a non-empty list or a range table", where,
              'e.g. "controller.kind" = ["adp", "baseline"]')
    return Axis(key, values=tuple(raw))


def campaign_from_dict(data: dict, source: str = "campaign") -> CampaignSpec:
    """A :class:`CampaignSpec` from the dict of a campaign file (``source`` names it in errors)."""
    where = str(source)
    if not isinstance(data, dict):
        _fail("a campaign must be a table", where, "see docs/campaigns.md")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        _fail(f"unknown key(s) {unknown}", where, f"allowed keys are {list(TOP_KEYS)}")

    def typed(key, kind, default, check=lambda v: True, hint=""):
        value = data.get(key, default)
        if isinstance(value, bool) and kind is not bool or not isinstance(value, kind) or not check(value):
            _fail(f"{key} = {value!r} is not valid", where, hint)
        return value

    name = typed("name", str, Path(where).stem,
                 lambda v: bool(v) and v not in (".", "..") and not any(c in v for c in "/\\") and v == v.strip(),
                 "a plain name such as 'my-sweep' (no path separators, not empty): the default output folder "
                 "is campaigns/<name>/")
    sampling = typed("sampling", str, "factorial", lambda v: v in SAMPLING, f"one of {SAMPLING}")
    samples = typed("samples", int, 0, lambda v: v >= 0, "the number of random points, an integer >= 1")
    if sampling == "random" and samples < 1:
        _fail("sampling = 'random' needs samples >= 1", where, "e.g. samples = 100")
    seeds = data.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool) and seeds >= 1:
        seeds = list(range(seeds))
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
            or len(set(seeds)) != len(seeds)):
        _fail(f"seeds = {seeds!r} must be a count >= 1 or a list of distinct integers >= 0", where,
              "e.g. seeds = 10 (seeds 0..9) or seeds = [3, 7]")
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        _fail("[set] must be a table of dotted keys", where, '"simulation.duration" = 20.0')
    raw_axes = data.get("axes", {})
    if not isinstance(raw_axes, dict):
        _fail("[axes] must be a table of dotted keys", where, '"controller.kind" = ["adp", "baseline"]')
    axes = tuple(_axis(k, v, where) for k, v in raw_axes.items())
    points = ()
    if sampling == "list":
        axes, points = _list_points(data.get("points"), axes, where)
    elif "points" in data:
        _fail("points are the runs of sampling = 'list'", where, "set sampling = 'list', or drop points")
    keys = [a.key for a in axes]
    if "simulation.seed" in keys or "simulation.seed" in fixed:
        _fail("simulation.seed is set by the top-level 'seeds'", where, "write seeds = [...] instead")
    for axis in axes:
        if axis.is_range and sampling == "factorial" and axis.num < 2:
            _fail(f"axis '{axis.key}' is a range without 'num' in a factorial campaign", where,
                  "give num = the number of grid points")
        if axis.key in fixed:
            _fail(f"'{axis.key}' is both in [set] and in [axes]", where, "keep one")
    base = typed("base", str, "")
    if not base and "scenario" not in keys:
        _fail("no base scenario", where, "set base = 'paper-a' (a shipped name or a file) "
              "or an axis 'scenario'")
    report = data.get("report", {})
    if not isinstance(report, dict) or set(report) - set(REPORT_KEYS):
        _fail(f"[report] = {report!r} has unknown keys", where, f"allowed keys are {list(REPORT_KEYS)}")
    heatmap = report.get("heatmap", keys[:2] if len(keys) >= 2 else [])
    if not isinstance(heatmap, list) or (heatmap and (len(heatmap) != 2 or not set(heatmap) <= set(keys))):
        _fail(f"report.heatmap = {heatmap!r} must name two axes", where, f"the axes are {keys}")
    metric = report.get("metric", "joint_max_post")
    if metric not in METRIC_COLUMNS:
        _fail(f"report.metric = {metric!r} is not a metric column", where, f"use one of {list(METRIC_COLUMNS)}")
    diagnose = typed("diagnose", bool, False)
    calibration = typed("calibration", str, "")
    if calibration:
        if not diagnose:
            _fail(f"calibration = {calibration!r} without diagnose = true", where,
                  "the calibration sets the diagnosis's thresholds: add diagnose = true, or drop it")
        from ..analysis.diagnosis import load_calibration

        beside = Path(where).parent / calibration if where != "campaign" else Path(calibration)
        calibration = str(beside.resolve())
        load_calibration(calibration)  # a missing or malformed file is an error now, not in every run
    settle = typed("settle", (int, float), 5.0, lambda v: math.isfinite(v) and v >= 0, "seconds, >= 0")
    post_delay = typed("post_delay", (int, float), 1.0, lambda v: math.isfinite(v) and v >= 0, "seconds, >= 0")
    return CampaignSpec(name=name, settle=float(settle), post_delay=float(post_delay), base=base, sampling=sampling,
                        samples=samples,
                        sampling_seed=typed("sampling_seed", int, 0), seeds=tuple(seeds),
                        save_results=typed("save_results", bool, False), diagnose=diagnose, calibration=calibration,
                        fixed=tuple(fixed.items()),
                        axes=axes, heatmap=tuple(heatmap), metric=metric,
                        description=typed("description", str, ""), source=where, points=points)


def _list_points(raw, axes: tuple, where: str) -> tuple[tuple, tuple]:
    """(axes, points) of ``sampling = "list"``: ``points`` is a list of tables with the same
    keys (the axes, in the first point's order; each axis's values are those the points take),
    one point per table; ``[axes]`` must be empty (the points are the axes)."""
    if axes:
        _fail("sampling = 'list' takes its axes from 'points', not from [axes]", where,
              "move the swept values into the point tables, or use sampling = 'factorial'")
    if not isinstance(raw, list) or not raw or not all(isinstance(p, dict) and p for p in raw):
        _fail(f"points = {raw!r} must be a non-empty list of tables of dotted keys", where,
              'e.g. points = [{scenario = "a.toml", "faults.joint" = 0}, {scenario = "b.toml", "faults.joint" = 2}]')
    keys = list(raw[0])
    for i, point in enumerate(raw):
        if sorted(point) != sorted(keys):
            _fail(f"points[{i}] has the keys {sorted(point)}, points[0] has {sorted(keys)}", where,
                  "every point sets the same keys")
    values = {k: [] for k in keys}
    for point in raw:
        for k in keys:
            if point[k] not in values[k]:
                values[k].append(point[k])
    return (tuple(Axis(k, values=tuple(values[k])) for k in keys),
            tuple(tuple(point[k] for k in keys) for point in raw))


def load_campaign(path) -> CampaignSpec:
    """Read a campaign TOML file; a relative ``base`` or ``scenario`` value is looked up
    beside the file first, then among the shipped scenarios."""
    path = Path(path)
    if not os.path.isfile(path):  # never raises (a name too long for the file system is no file)
        _fail("campaign file not found", str(path), "give the path to a campaign .toml "
              "(examples/campaigns/ has the shipped ones)")
    return campaign_from_dict(read_toml(path, CampaignError), source=str(path))


# ---------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Run:
    """One run of a campaign: the overrides of its point (dotted key -> value) and its id, a
    hash of those overrides (stable across file reorderings, so resume finds it)."""

    run_id: str
    index: int
    overrides: tuple          # ((key, value), ...): 'scenario', the [set] keys, the axes, the seed

    @property
    def seed(self) -> int:
        return int(dict(self.overrides)["simulation.seed"])


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def label(value) -> str:
    """A table cell for an axis value: numbers and strings as written, tables as JSON."""
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, dict) and "kind" in value:  # a fault table: step(value=2)
        return f"{value['kind']}(" + ",".join(f"{k}={label(v)}" for k, v in value.items() if k != "kind") + ")"
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        return "+".join(label(v) for v in value)
    if isinstance(value, list) and not value:
        return "none"  # the faults of a fault-free run
    return _canonical(value)


def expand(campaign: CampaignSpec) -> list[Run]:
    """The campaign's runs, in a deterministic order: seed by seed, each over every point, so
    that an interrupted campaign already covers every point (tasks start in this order)."""
    axes = campaign.axes
    if campaign.sampling == "factorial":
        points = list(itertools.product(*(a.grid() for a in axes)))
    elif campaign.sampling == "list":
        points = list(campaign.points)
    else:
        rng = np.random.default_rng(campaign.sampling_seed)
        points = [tuple(a.draw(rng) for a in axes) for _ in range(campaign.samples)]
    runs, seen = [], set()
    free_points = any(a.key == "faults" for a in axes)  # faults = [] in the axis: fault-free points among faulty ones
    for seed in campaign.seeds:
        for point in points:
            over = {"scenario": campaign.base} if campaign.base else {}
            over.update(dict(campaign.fixed))
            over.update({a.key: v for a, v in zip(axes, point)})
            over["simulation.seed"] = seed
            if free_points and over.get("faults") == []:  # fault-free: no fault to set a field of
                over = {k: v for k, v in over.items() if not k.startswith("faults.")}
            run_id = hashlib.sha1(_canonical(over).encode()).hexdigest()[:12]
            if run_id in seen:  # a random campaign drew the same point twice, or a fault-free one again
                continue
            seen.add(run_id)
            runs.append(Run(run_id, len(runs), tuple(over.items())))
    return runs


def _base_path(name: str, source: str) -> str:
    if not isinstance(name, str) or not name:
        _fail(f"scenario = {name!r} is not a scenario name or file", source or "campaign",
              "a shipped name such as 'paper-a' or a path to a scenario .toml")
    beside = Path(source).parent / name
    return str(beside) if source and os.path.isfile(beside) else name


def scenario_of(run: Run, source: str = ""):
    """The resolved :class:`~ftpf.scenario.Scenario` of a run."""

    over = dict(run.overrides)
    scenario = load_scenario(_base_path(over.pop("scenario"), source))
    fault_fields = {k.split(".", 1)[1]: v for k, v in over.items() if k.startswith("faults.")}
    plain = {k: v for k, v in over.items() if not k.startswith("faults.")}
    if "faults" in plain:
        value = plain.pop("faults")
        faults = value if isinstance(value, list) else [value]
        if not all(isinstance(f, dict) for f in faults):
            raise CampaignError(f"faults = {value!r}: a fault table or a list of fault tables",
                                where="campaign axis 'faults'", hint='e.g. {kind = "step", value = 2.0}')
        plain["faults"] = faults
    for section, example in TABLE_AXES.items():
        if section in plain:
            value = plain.pop(section)
            if not isinstance(value, dict):
                raise CampaignError(f"{section} = {value!r}: a table of [{section}] keys",
                                    where=f"campaign axis '{section}'", hint=f"e.g. {example}")
            plain.update({f"{section}.{k}": v for k, v in value.items()})
    scenario = with_overrides(scenario, plain) if plain else scenario
    if fault_fields:
        data = scenario_to_dict(scenario)
        if not data["faults"]:
            raise CampaignError(f"{sorted('faults.' + k for k in fault_fields)} given but the run has no fault",
                                where="campaign", hint="add an axis 'faults' or faults to the base scenario")
        data["faults"] = [{**f, **fault_fields} for f in data["faults"]]
        scenario = scenario_from_dict(data)
    return scenario


def validate(campaign: CampaignSpec, runs: list[Run]) -> None:
    """Check every run before anything runs: its keys and values resolve to a scenario, and the
    scenario builds (robot, environment, reference, faults, controller; a short reference, so
    a path that is unreachable late in the run is only found by the run itself).

    Raises
    ------
    CampaignError
        Naming the run's axis values and the field that is wrong.
    """
    # deferred: checking a campaign builds its runs only when asked to
    from ..run.build import build

    checked = set()
    for run in runs:
        over = {k: v for k, v in run.overrides if k != "simulation.seed"}
        key = _canonical(over)
        if key in checked:
            continue
        checked.add(key)
        try:
            scenario = scenario_of(run, campaign.source)
            short = min(scenario.simulation.duration, 10.0 / scenario.simulation.control_rate)
            build(with_overrides(scenario, {"simulation.duration": short}))
        except FtpfError as exc:
            point = ", ".join(f"{k} = {label(v)}" for k, v in run.overrides
                              if k in {a.key for a in campaign.axes} or k == "scenario")
            where = f"{campaign.source}, run {run.index} ({point})" if point else campaign.source
            raise CampaignError(f"{exc.what} [{exc.where}]" if exc.where else exc.what, where=where,
                                hint=exc.hint or "see docs/campaigns.md") from None
