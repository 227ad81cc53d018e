"""The report of a run: tables and figures computed from its results database alone."""

from grasprefine.report.summary import RunSummary, Table
from grasprefine.report.write import write_report
from grasprefine.stats import wilson_interval

__all__ = ["RunSummary", "Table", "wilson_interval", "write_report"]
