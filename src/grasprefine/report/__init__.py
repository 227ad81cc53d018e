"""The report of a run: tables and figures computed from its results database alone."""

from grasprefine.report.summary import RunSummary, Table, wilson_interval
from grasprefine.report.write import write_report

__all__ = ["RunSummary", "Table", "wilson_interval", "write_report"]
