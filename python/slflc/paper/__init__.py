"""The paper's studies, each reproducible from Python or ``slflc reproduce``."""

from slflc.paper.second_order import SecondOrderStudy, run_study
from slflc.paper.case_studies import CASES, PAPER, load_case
from slflc.paper.calibration import calibrate
from slflc.paper.reproduce import SECTIONS, write_report

__all__ = [
    "SecondOrderStudy", "run_study", "CASES", "PAPER", "load_case", "calibrate", "SECTIONS",
    "write_report",
]
