"""Figures, ``summary.json`` and the self-contained ``report.html``, built from saved runs only."""

from .build import build_report, load_runs, summarise

__all__ = ["build_report", "load_runs", "summarise"]
