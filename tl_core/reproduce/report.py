"""The report: one self-contained HTML file (plotly.js inline, no network) and a PNG per figure."""

from __future__ import annotations

import html
import time
from pathlib import Path
from typing import Any

from tl_core.reproduce.figure import ClaimResult, FigureResult

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { margin-bottom: 0.2em; } h2 { margin-top: 2em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; width: 100%; margin: 0.5em 0 1em; }
td, th { border: 1px solid #ddd; padding: 0.35em 0.6em; vertical-align: top; text-align: left; }
th { background: #f4f4f4; } .holds { color: #137333; font-weight: bold; }
.fails { color: #b3261e; font-weight: bold; } .note { color: #555; font-style: italic; }
.inconclusive { color: #8a5a00; font-weight: bold; } .analytic { color: #555; }
.quick { background: #fff4ce; padding: 0.6em 1em; border: 1px solid #e8c547; }
table.seeds { width: auto; font-size: 0.9em; } table.seeds td { text-align: right; }
details { margin: 0.2em 0 0.8em; }
"""


def verdict(claim: ClaimResult) -> str:
    label = f'<span class="{claim.verdict}">{claim.verdict}</span>'
    return label + ('<br><span class="analytic">analytic</span>' if claim.analytic else "")


def measured(claim: ClaimResult) -> str:
    text = html.escape(claim.measured)
    if claim.mean is not None:
        se = "" if claim.se is None else f" ± {claim.se:.3g}"
        text += f"<br><b>{claim.mean:.3g}{se}</b>"
        if claim.seeds:
            text += f" over {len(claim.seeds)} seeds"
    return text


def per_seed_table(claim: ClaimResult) -> str:
    """The claim's numbers seed by seed, folded away under its row."""
    if not claim.per_seed or not claim.seeds:
        return ""
    names = list(claim.per_seed)
    rows = "".join(
        f"<tr><td>{seed}</td>"
        + "".join(f"<td>{claim.per_seed[name][i]:.4g}</td>" for name in names)
        + "</tr>"
        for i, seed in enumerate(claim.seeds)
    )
    header = "".join(f"<th>{html.escape(name)}</th>" for name in names)
    return (
        f"<details><summary>per seed: {html.escape(claim.measure)}</summary>"
        f"<table class='seeds'><tr><th>seed</th>{header}</tr>{rows}</table></details>"
    )


def write_report(results: list[FigureResult], out: Path, settings: dict[str, Any]) -> Path:
    """`out/report.html` and `out/figures/<name>-<i>.png`; returns the HTML path."""
    import plotly.offline

    out.mkdir(parents=True, exist_ok=True)
    figures_dir = out / "figures"
    figures_dir.mkdir(exist_ok=True)
    png_errors = export_pngs(results, figures_dir)
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'>"
        f"<title>Time limits in RL: reproduction</title><style>{STYLE}</style>"
        f"<script>{plotly.offline.get_plotlyjs()}</script></head><body>",
        "<h1>Time limits in reinforcement learning: reproduction</h1>",
        f"<p>Pardo, Tavakoli, Levdik and Kormushev, ICML 2018. Made by "
        f"<code>{html.escape(settings['command'])}</code> on "
        f"{time.strftime('%Y-%m-%d %H:%M')}; code {html.escape(str(settings['code']))}; "
        f"store <code>{html.escape(str(settings['store']))}</code>.</p>",
    ]
    if settings["quick"]:
        parts.append(
            "<p class='quick'><b>Quick mode:</b> fewer seeds, fewer steps and shorter "
            "evaluations than the paper, as each figure's settings say. Run without "
            "<code>--quick</code> (seeds 0, 1000, ..., 9000) for the paper's settings."
            "</p>"
        )
    parts.append(
        "<h2>Claims</h2><p>Verdicts: <i>holds</i> and <i>fails</i> by the measure named with "
        "each claim, fixed in the code before the numbers were in; <i>inconclusive</i> where "
        "a difference is within 2 standard errors over seeds. <i>analytic</i>: checked "
        "against an exact solution.</p><table><tr><th>figure</th><th>the paper</th>"
        "<th>measure</th><th>measured here (mean ± s.e.)</th><th>verdict</th></tr>"
    )
    for result in results:
        for claim in result.claims:
            parts.append(
                f"<tr><td><a href='#{result.name}'>{html.escape(claim.figure)}: "
                f"{html.escape(result.title)}</a></td><td>“{html.escape(claim.claim)}”</td>"
                f"<td>{html.escape(claim.measure)}</td><td>{measured(claim)}</td>"
                f"<td>{verdict(claim)}</td></tr>"
            )
    parts.append("</table>")
    for result in results:
        parts.append(
            f"<h2 id='{result.name}'>{html.escape(result.title)} "
            f"<small>({html.escape(result.paper)})</small></h2>"
        )
        parts.append(f"<p>Settings: {html.escape(result.settings)}.</p>")
        for note in result.notes:
            parts.append(f"<p class='note'>{html.escape(note)}</p>")
        if result.claims:
            parts.append("<table><tr><th>the paper</th><th>measured here</th><th>verdict</th></tr>")
            for claim in result.claims:
                parts.append(
                    f"<tr><td>“{html.escape(claim.claim)}”<br><small>measure: "
                    f"{html.escape(claim.measure)}</small></td>"
                    f"<td>{measured(claim)}{per_seed_table(claim)}</td>"
                    f"<td>{verdict(claim)}</td></tr>"
                )
            parts.append("</table>")
        for index, figure in enumerate(result.figures):
            parts.append(
                figure.to_html(
                    full_html=False, include_plotlyjs=False, config={"displaylogo": False}
                )
            )
            parts.append(f"<p class='note'>PNG: figures/{result.name}-{index + 1}.png</p>")
    if png_errors:
        parts.append(f"<p class='note'>PNG export: {html.escape(png_errors[0])}</p>")
    parts.append("</body></html>")
    path = out / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def export_pngs(results: list[FigureResult], directory: Path) -> list[str]:
    """Each figure as a PNG (plotly + kaleido, which drives a local Chromium)."""
    errors: list[str] = []
    for result in results:
        for index, figure in enumerate(result.figures):
            try:
                figure.write_image(
                    directory / f"{result.name}-{index + 1}.png",
                    width=1100,
                    height=figure.layout.height or 450,
                )
            except Exception as error:  # kaleido missing, or no Chromium to drive
                errors.append(
                    f"{type(error).__name__}: {error}; install chromium "
                    "(apt-get install chromium) for PNGs"
                )
                return errors
    return errors
