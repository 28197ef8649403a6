"""Reports: the paper's tables (CSV and Markdown) and figures from a results directory."""

from vah.report.build import write_report
from vah.report.tables import ccr_table, coverage_table, csv_text, summary_table

__all__ = ["ccr_table", "coverage_table", "csv_text", "summary_table", "write_report"]
