"""Check your own code: a table of `tl probe` results, read from the run store.

Each row is the newest result of one target with one set of settings: the verdict, whether
it bootstraps at truncations and is time-aware, and its values on the constant probe (first
and last step of an episode, under both limits) beside each treatment's exact values. Rows
shipped in static/probes/ are added to the store once and marked as such; Refresh re-reads
the store, so a `tl probe` run in a terminal appears as a new row. The view trains nothing.
"""

from __future__ import annotations

import html
import json
import threading
import time
from typing import Any, ClassVar

from app.exports import ExportPanel, Table
from app.views import view_title
from tl_core.cli.probe import overrides_text
from tl_core.probe import answers as a
from tl_core.probe.answers import exact_answers
from tl_core.probe.probes import GAMMA, PROBES
from tl_core.shipped import STATIC_DIR

SHIPPED_RESULTS = STATIC_DIR / "probes" / "results.json"
TABLE_WIDTH = 880  # fits the canvas beside the side panel at 1280 px
# fixed column widths (px): the browser's automatic layout squeezed the verdicts whenever a
# long value sat in another column
COLUMNS = "".join(f"<col style='width:{w}px'>" for w in (180, 215, 95, 70, 150, 150))
MARGIN = 16
TREATMENTS = {a.BOOTSTRAPS: "bootstraps", a.TERMINATES: "stops", a.TIME_AWARE: "time-aware"}
CELL = "padding:5px 8px;border-bottom:1px solid #ddd;vertical-align:top;text-align:left"
NUMBERS = CELL + ";white-space:nowrap"
NOTE = "color:#555;font-size:12px"
EXPLANATION = (  # HTML
    "Each probe is a tiny environment whose exact values are known. On the constant probe "
    "(one state, a reward of 0.1 a step, γ = 0.9) a learner that bootstraps at truncations "
    "converges to r/(1−γ) whatever the time limit; one that treats truncations as "
    "terminations learns less, and less under the short limit than under the long one; a "
    "time-aware one's value falls as the end nears. So the dependence on T gives the "
    "treatment away, without reading the code. To probe yours, write a factory "
    "<code>make(env, gamma)</code> that returns an object with <code>learn(steps)</code> and "
    "<code>value(obs)</code> (see <code>tl_core/probe/protocol.py</code>) and run the command "
    "above from the folder that holds the module; its row appears here after Refresh."
)
COMMAND = "tl probe mymodule:make_agent"


def import_shipped(store) -> list[str]:
    """Add the shipped probe results to `store` (never over a measured one); their keys, in
    the file's order."""
    if not SHIPPED_RESULTS.exists():
        return []
    shipped = json.loads(SHIPPED_RESULTS.read_text())
    return [store.add_probe_result(result, shipped=True) for result in shipped]


def newest_per_setting(
    rows: list[dict[str, Any]], shipped_order: list[str]
) -> list[dict[str, Any]]:
    """The newest row of each target and settings (`rows` are newest first): the measured
    ones newest first, then the shipped ones in `shipped_order` (their keys)."""
    seen, newest = set(), []
    for row in rows:
        result = row["result"]
        identity = json.dumps([result["target"], result["settings"]], sort_keys=True, default=str)
        if identity not in seen:
            seen.add(identity)
            newest.append(row)
    position = {key: index for index, key in enumerate(shipped_order)}

    def place(row: dict[str, Any]) -> tuple[int, float]:
        if not row["shipped"]:
            return 0, -row["created"]
        return 1, position.get(row["key"], len(position))

    return sorted(newest, key=place)


def number(value: float | list[float] | None) -> str:
    if value is None:
        return "–"
    if isinstance(value, list):
        return f"{value[0]:.3f}–{value[1]:.3f}"
    return f"{value:.3f}"


def first_to_last(first, last) -> str:
    return number(first) if last is None or last == first else f"{number(first)} → {number(last)}"


def yes_no(value: bool | None) -> str:
    return {True: "yes", False: "no", None: "undetermined"}[value]


CONSTANT_RUNS = PROBES["constant"]


def exact_cell(run) -> str:
    """Each treatment's exact values on one constant-probe run, first step → last step."""
    answers = exact_answers(run, GAMMA)
    lines = [
        f"{label} {first_to_last(*answers[name].to_json().values())}"
        for name, label in TREATMENTS.items()
    ]
    return "<br>".join(lines)


def measured_cell(result: dict[str, Any], run) -> str:
    evidence = result["evidence"].get(run.name, {})
    measured = evidence.get("measured")
    if not measured:
        return "–"
    first, last = measured["first_step"]["mean"], measured.get("last_step", {}).get("mean")
    settled = "" if evidence.get("converged") else f"<br><span style='{NOTE}'>not converged</span>"
    return f"{first_to_last(first, last)}{settled}"


def verdict_cell(verdict: str) -> str:
    headline, _, detail = verdict.partition(": ")
    detail_html = f"<br><span style='{NOTE}'>{html.escape(detail)}</span>" if detail else ""
    return f"<b>{html.escape(headline)}</b>{detail_html}"


def target_cell(row: dict[str, Any]) -> str:
    result = row["result"]
    origin = "shipped" if row["shipped"] else "measured"
    when = time.strftime("%Y-%m-%d %H:%M", time.localtime(row["created"]))
    return (
        f"<code style='white-space:nowrap'>{html.escape(result['target'])}</code>"
        f"<br><span style='{NOTE}'>{html.escape(overrides_text(result))}</span>"
        f"<br><span style='{NOTE}'>{origin}, {when}<br>"
        f"{result['steps']:,} steps × {len(result['seeds'])} seeds, "
        f"{result['seconds']:.0f} s</span>"
    )


def table_html(rows: list[dict[str, Any]]) -> str:
    heads = ["Target", "Verdict", "Bootstraps at truncation", "Time-aware"]
    heads += [f"Constant probe, T={run.time_limit}<br>first → last step" for run in CONSTANT_RUNS]
    header = "".join(f"<th style='{CELL}'>{h}</th>" for h in heads)
    exact = f"<td style='{CELL}' colspan=4><i>exact values of each treatment</i></td>"
    exact += "".join(
        f"<td style='{NUMBERS};{NOTE}'>{exact_cell(run)}</td>" for run in CONSTANT_RUNS
    )
    body = []
    for row in rows:
        result = row["result"]
        cells = [
            (CELL, target_cell(row)),
            (CELL, verdict_cell(result["verdict"])),
            (CELL, yes_no(result["bootstraps_at_truncation"])),
            (CELL, yes_no(result["time_aware"])),
            *((NUMBERS, measured_cell(result, run)) for run in CONSTANT_RUNS),
        ]
        body.append("<tr>" + "".join(f"<td style='{s}'>{c}</td>" for s, c in cells) + "</tr>")
    if not body:
        body.append(f"<tr><td style='{CELL}' colspan=6>no probe results stored yet</td></tr>")
    return (
        "<div style='font-size:13px;line-height:1.35;padding-right:14px'>"
        "<table style='border-collapse:collapse;width:100%;table-layout:fixed;"
        "overflow-wrap:anywhere'>"
        f"<colgroup>{COLUMNS}</colgroup><thead><tr>{header}</tr><tr>{exact}</tr></thead><tbody>{''.join(body)}</tbody>"
        "</table>"
        f"<p style='margin-top:12px'>Probe your own learner: <code>{COMMAND}</code></p>"
        f"<p style='{NOTE};font-size:13px'>{EXPLANATION}</p></div>"
    )


class ProbeResultsView:
    id = "probe-results"
    title = view_title("probe-results")
    summary = (
        "What `tl probe` measured: which treatment of time limits each learner implements, "
        "judged by its values on probe environments against the exact ones."
    )
    # no common controls: nothing to share in a link, nothing to train
    gamma_control: ClassVar[bool] = False
    time_limit_range: ClassVar[tuple[int, int] | None] = None
    max_seeds: ClassVar[int] = 1

    def __init__(self, session) -> None:
        self.session = session
        self.gui = session.client.gui
        self.store = session.manager.store
        self.lock = threading.Lock()
        self.folder = self.gui.add_folder(self.title)
        with self.folder:
            self.gui.add_markdown(self.summary)
            self.refresh_button = self.gui.add_button(
                "Refresh", hint="Read the store again (after a tl probe in a terminal)"
            )
            self.status = self.gui.add_markdown("")
            self.gui.add_markdown(f"Probe your own code:\n\n`{COMMAND}`")
            self.exports = ExportPanel(self)
        self.panel = self.gui.add_panel(visible=False)
        with self.panel.add_tab("Probe results (tl probe)"):
            self.table = self.gui.add_html("")
        self.panel.float(x=MARGIN, y=MARGIN, width=TABLE_WIDTH)
        self.refresh_button.on_click(lambda _event: self.refresh())
        self.shipped_order = import_shipped(self.store)
        self.refresh()
        self.set_visible(False)

    def refresh(self) -> None:
        with self.lock:
            rows = newest_per_setting(self.store.probe_results(), self.shipped_order)
            self.table.content = table_html(rows)
            measured = sum(not row["shipped"] for row in rows)
            self.status.content = (
                f"{len(rows)} results ({measured} measured here, {len(rows) - measured} "
                f"shipped), read at {time.strftime('%H:%M:%S')}"
            )

    # -- what the session asks of a view -------------------------------------------------

    def set_visible(self, visible: bool) -> None:
        self.folder.visible = visible
        self.panel.visible = visible

    def request_runs(self, force: bool = False) -> None:
        """Nothing to train: the results come from `tl probe`."""

    def apply_settings(self, settings: dict[str, Any], options: dict[str, Any]) -> None:
        """No settings of its own."""

    def current_settings(self) -> dict[str, Any]:
        return {}

    def export_table(self) -> Table:
        """The table's rows: the exact values of each treatment, then each result with its
        verdict and its values on the constant probe (first and last step, per limit)."""
        rows: list[tuple] = []
        for name, label in TREATMENTS.items():
            exact = [exact_answers(run, GAMMA)[name].to_json() for run in CONSTANT_RUNS]
            values = [v for answer in exact for v in (answer["first_step"], answer["last_step"])]
            rows.append((f"exact: {label}", "", "exact", None, None, None, None, *values))
        for row in newest_per_setting(self.store.probe_results(), self.shipped_order):
            result = row["result"]
            values = []
            for run in CONSTANT_RUNS:
                measured = result["evidence"].get(run.name, {}).get("measured") or {}
                values.append(measured.get("first_step", {}).get("mean"))
                values.append(measured.get("last_step", {}).get("mean"))
            origin = "shipped" if row["shipped"] else "measured"
            when = time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(row["created"]))
            which = (result["target"], overrides_text(result), origin, when)
            verdict = (result["verdict"], result["bootstraps_at_truncation"], result["time_aware"])
            rows.append((*which, *verdict, *values))
        steps = [f"T{run.time_limit}_{at}" for run in CONSTANT_RUNS for at in ("first", "last")]
        columns = ("target", "settings", "origin", "created", "verdict", "bootstraps", "time_aware")
        return Table.of((*columns, *steps), rows)

    def close(self) -> None:
        """Nothing runs in the background."""
