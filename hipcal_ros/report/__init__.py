"""``hipcal report``: the chapter's figures, tables and a summary from a solutions bag.
Each calibration adds its figures in a module of its own (``calibrations/<name>/report.py``,
named in its plugin.py) through
:func:`hipcal_ros.report.registry.figure` / :func:`~hipcal_ros.report.registry.table`."""
from .registry import FIGURES, TABLES, Skip, Table, figure, table

__all__ = ["FIGURES", "TABLES", "Skip", "Table", "figure", "table"]
