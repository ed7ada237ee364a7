"""`tl reproduce`: each of the paper's figures and claims, measured, in one offline report.

Every figure declares the runs it needs; all of them are submitted at once to the run
manager (local workers or Ray), so finished runs come from the store and a second call is
fast, and the shipped checkpoints of `static/` count as finished runs. Each figure then
draws itself and checks the paper's claims against what was measured: a verdict per claim.
"""

from __future__ import annotations

from tl_core.reproduce.figure import Context, FigureResult
from tl_core.reproduce.figures import FIGURES
from tl_core.reproduce.report import write_report

__all__ = ["FIGURES", "Context", "FigureResult", "write_report"]
