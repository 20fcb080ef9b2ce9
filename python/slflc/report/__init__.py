"""What a flight or a study leaves for a reader: figures, HTML/Markdown reports, summaries and prose."""

from slflc.report.flight_report import Report
from slflc.report.plots import flight_panels, second_order_panels
from slflc.report.campaign_report import write_campaign_report
from slflc.report.summary import machine, save_summary
from slflc.report.runs import fly_all, simulate_to, summarize

__all__ = [
    "Report", "flight_panels", "second_order_panels", "write_campaign_report", "machine",
    "save_summary", "fly_all", "simulate_to", "summarize",
]
