"""Fault campaigns and parameter sweeps: many runs of one base scenario, on Dask.

A campaign file (TOML, see ``docs/campaigns.md``) names a base scenario, fixed overrides
(``[set]``), the axes to sweep (``[axes]``, each a dotted scenario key with a list of values
or a range) and the seeds; :func:`expand` turns it into :class:`Run` s, full factorial or
sampled at random from a seed. Every run is checked before anything runs (:func:`validate`):
an unknown key or a bad value fails naming the field and the axis value.

:func:`run_campaign` runs them as Dask tasks into a ``table.csv`` that survives interruption
(``resume``), showing its progress; :mod:`ftpf.campaign.runner` says how. :func:`load_table`
gives the table as numpy arrays (from ``table.npz``, or parsing ``table.csv``), and
:func:`write_report` the summary per controller, the figures and ``report.md``.

Special axis keys besides the scenario's dotted keys:

* ``scenario``: the base scenario itself (shipped names or files), e.g. one axis over robots;
* ``faults``: a list of fault tables or of lists of fault tables (several faults at once);
* ``faults.FIELD``: sets ``FIELD`` (``joint``, ``onset``, ``value``, ...) on every fault of
  the run;
* the seeds (top-level ``seeds``) set ``simulation.seed``, which draws the measurement noise,
  the initial offset and the nominal-model error (``[noise]``, :mod:`ftpf.run.noise`).

The package re-exports the public names of its modules:

* :mod:`ftpf.campaign.spec`: the campaign file (:class:`CampaignSpec`, :class:`Axis`,
  :func:`load_campaign`, :func:`campaign_from_dict`), its runs (:class:`Run`, :func:`expand`,
  :func:`scenario_of`, :func:`label`) and checking them (:func:`validate`), ``METRIC_COLUMNS``,
  ``METRIC_UNITS``;
* :mod:`ftpf.campaign.table`: the append-only results table, :func:`read_table` (rows as dicts
  of strings), :func:`load_table` (columns as numpy arrays), :func:`write_npz`;
* :mod:`ftpf.campaign.runner`: :func:`execute`, :func:`run_campaign`, :class:`CampaignOutcome`;
* :mod:`ftpf.campaign.report`: :func:`summarize`, :func:`write_report`, :func:`numeric`.
"""

from .report import AXIS_UNITS, SUMMARY_COLUMNS, numeric, summarize, write_report
from .runner import CampaignOutcome, execute, run_campaign
from .spec import (
                   METRIC_COLUMNS,
                   METRIC_UNITS,
                   REPORT_KEYS,
                   SAMPLING,
                   TOP_KEYS,
                   Axis,
                   CampaignSpec,
                   Run,
                   campaign_from_dict,
                   expand,
                   label,
                   load_campaign,
                   scenario_of,
                   validate,
)
from .table import (
                   NPZ,
                   NUMBER_COLUMNS,
                   ROW_COLUMNS,
                   TABLE,
                   TAIL_COLUMNS,
                   TEXT_COLUMNS,
                   load_table,
                   read_table,
                   write_npz,
)

__all__ = ["CampaignSpec", "Axis", "Run", "load_campaign", "campaign_from_dict", "expand", "validate",
           "execute", "run_campaign", "read_table", "load_table", "write_npz", "METRIC_COLUMNS", "METRIC_UNITS",
           "CampaignOutcome", "summarize", "write_report", "numeric",
           "scenario_of", "label", "TABLE", "NPZ", "TOP_KEYS", "REPORT_KEYS", "SAMPLING", "ROW_COLUMNS", "TAIL_COLUMNS",
           "TEXT_COLUMNS", "NUMBER_COLUMNS", "SUMMARY_COLUMNS", "AXIS_UNITS"]
