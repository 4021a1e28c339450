"""The life-prediction report: ``bridgelife report`` and the studies behind it.

One pipeline (:func:`run_report`): the scenario's DOE into a run store, the surrogate
(trained and validated, or reused while its metadata matches), physics points for the
speed study, life curves of the studies' scenario variants (cached), physics checks at
the life, and an HTML / Markdown report with PNG figures and CSV tables. Each study is
a function of :mod:`experiments.report.studies` returning a report section.
"""

from .config import ReportConfig, load_report_inputs
from .pipeline import STAGES, run_report

__all__ = ["run_report", "STAGES", "ReportConfig", "load_report_inputs"]
