"""Figures, ``summary.json`` and the self-contained ``report.html``, built from saved runs only."""

from .build import build_report, summarise
from .runs import load_runs

__all__ = ["build_report", "load_runs", "summarise"]
