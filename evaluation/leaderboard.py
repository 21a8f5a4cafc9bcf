"""A leaderboard of several ``hcm-eval`` results: the paper's table as Markdown, LaTeX or HTML.

Rows are methods (and stages), columns the paper's eight metrics, the lowest value of each
column in bold. The 95% CIs go in a second table (Markdown, LaTeX) or on hover (HTML ``title=``).
The per-sequence results come as one table per metric (sequences × methods), so every table
stays as narrow as the number of methods. The HTML file is self-contained: tables, top-down
trajectories (``evaluation.plots.plot_topdown``, one per sequence and method) and per-metric
bars by camera heuristic, all images embedded as base64 PNG; no script, no network.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from evaluation import paper
from evaluation.metrics import CAMERA_METRICS, PAPER_METRICS, UNITS
from evaluation.plots import new_figure, plot_topdown
from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import write_text
from hcm.io.dataset import Dataset
from hcm.io.predictions import read_prediction
from hcm.io.validate import missing_file

FORMATS = {".md": "markdown", ".tex": "latex", ".html": "html"}
#: The breakdown the bar charts use (``hcm-eval`` computes it by default).
BAR_FIELD = "camera.heuristic"
#: Trajectory plots cover at most this many sequences by default (one PNG per sequence and method).
DEFAULT_MAX_PLOT_SEQUENCES = 10
_REQUIRED_KEYS = ("overall", "per_sequence")
#: The top-level keys of a results file that name its row (hcm-eval copies them from PRED/method.json).
_LABEL_KEYS = ("method", "name", "stage")


@dataclass
class Entry:
    """One leaderboard row: a method's results.json and where it came from."""

    name: str
    stage: str | None
    path: Path
    results: dict[str, Any]

    @property
    def sequences(self) -> list[str]:
        return list(self.results["per_sequence"])

    def ci(self, metric: str) -> list[float] | None:
        return (self.results.get("overall_ci95") or {}).get(metric)


def _is_score(v: Any) -> bool:
    """A number to rank: JSON's true is an int to Python and NaN parses as a float, neither is one."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def read_results(path: str | Path) -> dict[str, Any]:
    """Read and check one ``hcm-eval --out`` file."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "a results JSON written by hcm-eval --out", missing_file(path))
    try:
        results = json.loads(path.read_text())
    except OSError as exc:  # permissions
        raise FormatError(path, None, "a readable results JSON", f"{type(exc).__name__}: {exc.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(path, None, "valid JSON", f"a parse error ({exc})") from None
    if not isinstance(results, dict):
        raise FormatError(path, None, "a JSON object", type(results).__name__)
    for key in _REQUIRED_KEYS:
        if not isinstance(results.get(key), dict):
            raise FormatError(path, key, "an object (hcm-eval results)", "missing" if key not in results else
                              type(results[key]).__name__)
    for m in PAPER_METRICS:
        v = results["overall"].get(m)
        if m not in results["overall"] or not (v is None or _is_score(v)):
            got = "missing" if m not in results["overall"] else json.dumps(v)
            raise FormatError(path, f"overall.{m}", "a finite number or null", got)
    cis = results.get("overall_ci95", {})
    if not isinstance(cis, dict):
        raise FormatError(path, "overall_ci95", "an object of [low, high] per metric", json.dumps(cis)[:60])
    for m, ci in cis.items():
        if not (ci is None or (isinstance(ci, list) and len(ci) == 2 and all(map(_is_score, ci)))):
            raise FormatError(path, f"overall_ci95.{m}", "null or [low, high], finite numbers", json.dumps(ci)[:60])
    for name, seq in results["per_sequence"].items():
        if not isinstance(seq, dict) or not isinstance(seq.get("metrics"), dict):
            raise FormatError(path, f"per_sequence.{name}.metrics", "an object of metrics", "missing")
        for m in PAPER_METRICS:  # the per-sequence tables rank these too
            v = seq["metrics"].get(m)
            if not (v is None or _is_score(v)):
                raise FormatError(path, f"per_sequence.{name}.metrics.{m}", "a finite number or null", json.dumps(v)[:60])
    for key in _LABEL_KEYS:  # a row's name: a list or a number there would be dropped without a word
        if key in results and not (isinstance(results[key], str) and results[key].strip()):
            raise FormatError(path, key, "a non-empty string (the method's name on the board)",
                              json.dumps(results[key])[:60])
    return results


def _label(results: dict[str, Any], key: str) -> str | None:
    for source in (results, results.get("config") or {}):
        if isinstance(source.get(key), str) and source[key]:
            return source[key]
    return None


def load_entries(paths: Sequence[str | Path], *, names: Sequence[str] | None = None) -> list[Entry]:
    """Read every results file; names from ``names``, else the file's ``method``/``name`` field,
    else its stem (``folder/stem`` where stems collide). All must cover the same sequences."""
    if not paths:
        raise HCMInputError("expected at least one results file, got none")
    if names is not None and len(names) != len(paths):
        raise HCMInputError(f"--names: expected {len(paths)} names (one per results file), got {len(names)}")
    if names is not None and not all(n.strip() for n in names):
        raise HCMInputError(f"--names: expected a non-empty name for every results file, got {','.join(names)!r}")
    paths = [Path(p) for p in paths]
    results = [read_results(p) for p in paths]
    stems = [p.stem for p in paths]
    entries = []
    for i, (p, r) in enumerate(zip(paths, results)):
        name = names[i] if names is not None else (_label(r, "method") or _label(r, "name"))
        if name is None:
            name = stems[i] if stems.count(stems[i]) == 1 else f"{p.parent.name}/{p.stem}"
        entries.append(Entry(name=name, stage=_label(r, "stage"), path=p, results=r))
    check_same_dataset(entries)
    return entries


def check_same_dataset(entries: Sequence[Entry]) -> None:
    """Every entry must score the same sequences as the first; the first that does not is named."""
    ref = entries[0]
    want = set(ref.sequences)
    for e in entries[1:]:
        got = set(e.sequences)
        if got != want:
            extra, missing = sorted(got - want), sorted(want - got)
            diff = "; ".join(part for part in (
                f"extra {', '.join(extra[:3])}{'…' if len(extra) > 3 else ''}" if extra else "",
                f"missing {', '.join(missing[:3])}{'…' if len(missing) > 3 else ''}" if missing else "") if part)
            raise FormatError(e.path, "per_sequence", f"the same sequences as {ref.path} ({len(want)})",
                              f"a different dataset ({diff})")


def best_mask(values: Sequence[float | None]) -> list[bool]:
    """True where a value equals the lowest non-missing one (ties all win)."""
    present = [v for v in values if v is not None]
    if not present:
        return [False] * len(values)
    low = min(present)
    return [v is not None and np.isclose(v, low, rtol=1e-12, atol=0.0) for v in values]


def _fmt(v: float | None) -> str:
    return "—" if v is None else f"{v:.1f}"


def _fmt_ci(ci: list[float] | None) -> str:
    return "—" if ci is None else f"[{ci[0]:.1f}, {ci[1]:.1f}]"


def _has_stage(entries: Sequence[Entry]) -> bool:
    return any(e.stage is not None for e in entries)


def overall_matrix(entries: Sequence[Entry]) -> tuple[list[list[float | None]], list[list[bool]]]:
    """Values ``[method][metric]`` of the paper's columns and their best-in-column flags."""
    values = [[e.results["overall"].get(m) for m in PAPER_METRICS] for e in entries]
    cols = [best_mask([row[j] for row in values]) for j in range(len(PAPER_METRICS))]
    return values, [[cols[j][i] for j in range(len(PAPER_METRICS))] for i in range(len(entries))]


def paper_rows(entries: Sequence[Entry]) -> list[tuple[str, tuple[float, ...]]]:
    """The paper's own figures for the board's rows that have a counterpart in its HCM table
    (:func:`evaluation.paper.row_for`: direct, GLAMR, SLAHMR, PACE and PACE's stages and ablations), as
    ``(the paper's row label, its eight figures)`` in the board's order, each paper row once."""
    out, seen = [], set()
    for e in entries:
        key = paper.row_for(e.name, e.stage)
        if key is not None and key not in seen:
            seen.add(key)
            out.append((paper.LABELS[key], paper.HCM_TABLE[key]))
    return out


#: Where the paper's columns split into human and camera motion (its Table 1's two groups).
N_HUMAN = len(PAPER_METRICS) - len(CAMERA_METRICS)
_GROUPS = (f"Human motion: {', '.join(PAPER_METRICS[:N_HUMAN])}; camera motion: {', '.join(CAMERA_METRICS)}.")
_PAPER_NOTE = (f"The paper's own figures on its HCM dataset ({paper.SOURCE}), not on this benchmark: for reading "
               "beside the table above, row by row.")


def per_sequence_matrix(entries: Sequence[Entry],
                        metric: str) -> tuple[list[str], list[list[float | None]], list[list[bool]]]:
    """For one metric: sequence names, values ``[sequence][method]`` and best-in-row flags."""
    seqs = entries[0].sequences
    values = [[e.results["per_sequence"][s]["metrics"].get(metric) for e in entries] for s in seqs]
    return seqs, values, [best_mask(row) for row in values]


# --- Markdown ---------------------------------------------------------------------------------

#: Markdown's inline syntax, escaped with a backslash: a name cannot open emphasis, code or a link.
_MD_SPECIAL = set("\\`*_~[]|")
#: HTML a Markdown renderer would pass through raw (a name holding ``<script>``): written as entities.
_MD_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


def _md_escape(text: str) -> str:
    """``text`` (a method, stage or sequence name from a results file) as literal text in a table cell:
    HTML as entities, Markdown syntax and the cell separator backslash-escaped, line breaks and other
    control characters as spaces (a newline would end the table row)."""
    text = str(text)
    out = []
    for i, c in enumerate(text):
        if c in _MD_ENTITIES:
            out.append(_MD_ENTITIES[c])
        elif c == "_" and 0 < i < len(text) - 1 and text[i - 1].isalnum() and text[i + 1].isalnum():
            out.append(c)  # inside a word (seq_00000) an underscore opens no emphasis (CommonMark)
        elif c in _MD_SPECIAL:
            out.append("\\" + c)
        elif not c.isprintable():
            out.append(" ")
        else:
            out.append(c)
    return "".join(out)


def markdown_board(entries: Sequence[Entry]) -> str:
    """The leaderboard, its CI table and one per-sequence table per metric, in Markdown."""
    stage = _has_stage(entries)
    lead = ["method"] + (["stage"] if stage else [])
    units = (f"Errors in mm; ACCEL and CAM ACCEL in {UNITS['ACCEL'].replace('^2', '²')}. Best (lowest) in bold. "
             + _GROUPS)

    def header(cols: Sequence[str], n_lead: int) -> list[str]:
        return ["| " + " | ".join(cols) + " |", "|" + "---|" * n_lead + "---:|" * (len(cols) - n_lead)]

    def lead_cells(e: Entry) -> list[str]:
        return [_md_escape(e.name)] + ([_md_escape(e.stage or "")] if stage else [])

    values, best = overall_matrix(entries)
    lines = ["# Leaderboard", "", units, ""] + header(lead + list(PAPER_METRICS), len(lead))
    for e, row, flags in zip(entries, values, best):
        cells = [f"**{_fmt(v)}**" if b else _fmt(v) for v, b in zip(row, flags)]
        lines.append("| " + " | ".join(lead_cells(e) + cells) + " |")
    theirs = paper_rows(entries)
    if theirs:
        lines += ["", "## The paper's figures", "", _PAPER_NOTE, ""] + header(["paper's row"] + list(PAPER_METRICS), 1)
        lines += ["| " + " | ".join([_md_escape(label)] + [_fmt(v) for v in vals]) + " |" for label, vals in theirs]
    lines += ["", "## 95% confidence intervals (bootstrap over sequences)", ""]
    lines += header(lead + list(PAPER_METRICS), len(lead))
    for e in entries:
        lines.append("| " + " | ".join(lead_cells(e) + [_fmt_ci(e.ci(m)) for m in PAPER_METRICS]) + " |")
    lines += ["", "## Per sequence", "", "One table per metric; best method of each sequence in bold."]
    for m in PAPER_METRICS:
        seqs, vals, flags = per_sequence_matrix(entries, m)
        lines += ["", f"### {m} ({UNITS[m].replace('^2', '²')})", ""]
        lines += header(["sequence"] + [_md_escape(e.name) for e in entries], 1)
        for s, row, fl in zip(seqs, vals, flags):
            lines.append("| " + " | ".join([_md_escape(s)] + [f"**{_fmt(v)}**" if b else _fmt(v) for v, b in zip(row, fl)])
                         + " |")
    return "\n".join(lines) + "\n"


# --- LaTeX ------------------------------------------------------------------------------------

_TEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def tex_escape(text: str) -> str:
    return "".join(_TEX_SPECIAL.get(c, c) for c in text)


def _tex_num(v: float | None, *, bold: bool = False) -> str:
    if v is None:
        return "--"
    return rf"\textbf{{{v:.1f}}}" if bold else f"{v:.1f}"


def _tex_table(caption: str, cols: Sequence[str], n_lead: int, rows: list[list[str]]) -> list[str]:
    spec = "l" * n_lead + "r" * (len(cols) - n_lead)
    out = [r"\begin{table}[t]", r"\centering", rf"\caption{{{caption}}}", rf"\begin{{tabular}}{{{spec}}}", r"\hline",
           " & ".join(tex_escape(c) for c in cols) + r" \\", r"\hline"]
    out += [" & ".join(r) + r" \\" for r in rows]
    out += [r"\hline", r"\end{tabular}", r"\end{table}", ""]
    return out


def latex_board(entries: Sequence[Entry]) -> str:
    """The same tables as :func:`markdown_board` as LaTeX ``table``/``tabular`` blocks (no packages needed)."""
    stage = _has_stage(entries)
    lead = ["Method"] + (["Stage"] if stage else [])

    def lead_cells(e: Entry) -> list[str]:
        return [tex_escape(e.name)] + ([tex_escape(e.stage or "")] if stage else [])

    values, best = overall_matrix(entries)
    rows = [lead_cells(e) + [_tex_num(v, bold=b) for v, b in zip(r, f)] for e, r, f in zip(entries, values, best)]
    out = ["% hcm-leaderboard: errors in mm, ACCEL and CAM ACCEL in mm/frame^2; best (lowest) in bold.", ""]
    out += _tex_table("Results (mm; ACCEL, CAM ACCEL in mm/frame$^2$). Best in bold. " + tex_escape(_GROUPS),
                      lead + list(PAPER_METRICS), len(lead), rows)
    theirs = paper_rows(entries)
    if theirs:
        out += _tex_table(tex_escape(_PAPER_NOTE), ["Paper's row"] + list(PAPER_METRICS), 1,
                          [[tex_escape(label)] + [_tex_num(v) for v in vals] for label, vals in theirs])
    ci_rows = [lead_cells(e) + [("--" if e.ci(m) is None else f"[{e.ci(m)[0]:.1f}, {e.ci(m)[1]:.1f}]")
                                for m in PAPER_METRICS] for e in entries]
    out += _tex_table("95\\% confidence intervals (bootstrap over sequences).", lead + list(PAPER_METRICS),
                      len(lead), ci_rows)
    for m in PAPER_METRICS:
        seqs, vals, flags = per_sequence_matrix(entries, m)
        rows = [[tex_escape(s)] + [_tex_num(v, bold=b) for v, b in zip(r, f)] for s, r, f in zip(seqs, vals, flags)]
        unit = UNITS[m].replace("^2", "$^2$")
        out += _tex_table(f"{tex_escape(m)} per sequence ({unit}). Best in bold.",
                          ["Sequence"] + [e.name for e in entries], 1, rows)
    return "\n".join(out)


# --- HTML -------------------------------------------------------------------------------------

def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _fig_png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _resolve(entry: Entry, key: str, override: str | Path | None = None) -> Path:
    """A folder named in ``config[key]`` (or ``override``), found as described below."""
    if override is not None:
        candidates = [Path(override)]
    else:
        raw = (entry.results.get("config") or {}).get(key)
        if not isinstance(raw, str):
            raise FormatError(entry.path, f"config.{key}", "the folder hcm-eval scored (for the trajectory plots)",
                              "missing")
        # hcm-eval writes the paths as given (often relative to where it ran): try that, then beside
        # the results file (a results.json kept next to its dataset/ and predictions/ folders).
        candidates = [Path(raw), entry.path.parent / raw, entry.path.parent / Path(raw).name]
    for c in candidates:
        if c.is_dir():
            return c
    flag = " (or pass --gt DATASET)" if key == "gt" else ""
    raise FormatError(entry.path, f"config.{key}", f"an existing folder for the trajectory plots{flag}",
                      f"{candidates[0]} (no such folder)")


def trajectory_pngs(entries: Sequence[Entry], *, gt_root: str | Path | None = None,
                    max_sequences: int = DEFAULT_MAX_PLOT_SEQUENCES) -> list[tuple[str, list[tuple[str, bytes]]]]:
    """Per sequence (the first ``max_sequences``), one top-down PNG per method: ``[(seq, [(method, png)])]``."""
    dataset = Dataset(_resolve(entries[0], "gt", gt_root))
    pred_dirs = [_resolve(e, "predictions") for e in entries]
    out = []
    with tempfile.TemporaryDirectory(prefix="hcm-leaderboard-") as tmp:
        for name in entries[0].sequences[:max_sequences]:
            gt = dataset.sequence(name)
            row = []
            for e, pred_dir in zip(entries, pred_dirs):
                pred = read_prediction(pred_dir / f"{name}.npz", n_frames=gt.n_frames, n_people=len(gt.people))
                png = Path(tmp) / "plot.png"
                plot_topdown(gt, pred, png, title=f"{name}: {e.name} vs ground truth")
                row.append((e.name, png.read_bytes()))
            out.append((name, row))
    return out


def heuristic_bar_pngs(entries: Sequence[Entry], *, field: str = BAR_FIELD) -> list[tuple[str, bytes]]:
    """One bar chart per paper metric: groups are the ``field`` breakdown's values, one bar per method.
    Empty when no results file carries that breakdown."""
    groups: dict[str, int] = {}
    for e in entries:
        for value, g in ((e.results.get("breakdowns") or {}).get(field) or {}).items():
            groups.setdefault(value, g.get("n_sequences", 0))
    if not groups:
        return []
    labels = sorted(groups)
    width = 0.8 / len(entries)
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    out = []
    for m in PAPER_METRICS:
        fig = new_figure(figsize=(4.2, 3.0))
        ax = fig.subplots()
        drawn = 0
        for i, e in enumerate(entries):
            bd = (e.results.get("breakdowns") or {}).get(field) or {}
            vals = [(bd.get(g) or {}).get("metrics", {}).get(m) for g in labels]
            x = np.arange(len(labels)) + (i - (len(entries) - 1) / 2) * width
            h = np.array([np.nan if v is None else v for v in vals], dtype=float)
            ax.bar(x, np.nan_to_num(h), width, color=colors[i % len(colors)], label=e.name)
            drawn += int(np.isfinite(h).sum())
        ax.set_xticks(np.arange(len(labels)), [f"{g}\n(n={groups[g]})" for g in labels], fontsize=8)
        ax.set_ylabel(UNITS[m].replace("^2", "²"), fontsize=8)
        ax.set_title(f"{m} by {field}", fontsize=9)
        top = 0.0
        for e in entries:
            bd = (e.results.get("breakdowns") or {}).get(field) or {}
            top = max([top] + [v for g in labels if (v := (bd.get(g) or {}).get("metrics", {}).get(m)) is not None])
        if drawn:
            ax.set_ylim(0, 1.3 * top if top > 0 else 1.0)  # headroom for the legend
        else:
            ax.text(0.5, 0.5, "no values", transform=ax.transAxes, ha="center", va="center")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        out.append((m, _fig_png(fig)))
    return out


_CSS = """body{font-family:system-ui,sans-serif;margin:2em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}th,td{border:1px solid #ccc;padding:3px 8px}
td.num{text-align:right;font-variant-numeric:tabular-nums}th{background:#f3f3f3}
td[title]{cursor:help}figure{display:inline-block;margin:0 1em 1em 0}figcaption{font-size:0.85em;color:#555}
img{max-width:100%}img.trajectory{width:440px}.cell{margin-right:1.5em}
.plots{display:flex;flex-wrap:wrap;align-items:flex-start}"""


def _h(text: str) -> str:
    return html.escape(str(text), quote=True)


def _html_num(v: float | None, *, bold: bool, title: str | None = None) -> str:
    cell = _h(_fmt(v))
    cell = f"<b>{cell}</b>" if bold else cell
    attr = f' title="{_h(title)}"' if title else ""
    return f'<td class="num"{attr}>{cell}</td>'


def _html_groups(n_lead: int) -> str:
    """The header row naming the human and the camera columns (the paper's Table 1 groups)."""
    return (f'<tr class="groups"><th colspan="{n_lead}"></th><th colspan="{N_HUMAN}">human motion</th>'
            f'<th colspan="{len(CAMERA_METRICS)}">camera motion</th></tr>')


def html_board(entries: Sequence[Entry], *, gt_root: str | Path | None = None,
               max_sequences: int = DEFAULT_MAX_PLOT_SEQUENCES) -> str:
    """One self-contained HTML page: the tables (CIs on hover), trajectories and heuristic bars."""
    stage = _has_stage(entries)
    lead = ["method"] + (["stage"] if stage else [])
    values, best = overall_matrix(entries)
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             "<title>HCM-bench leaderboard</title>", f"<style>{_CSS}</style></head><body>",
             "<h1>HCM-bench leaderboard</h1>",
             f"<p>{len(entries)} method{'s' if len(entries) != 1 else ''} on {len(entries[0].sequences)} sequences. Errors in mm; ACCEL and CAM ACCEL "
             "in mm/frame². Best (lowest) in bold; hover a value for its 95% bootstrap confidence interval.</p>",
             '<table id="leaderboard"><thead>' + _html_groups(len(lead))
             + "<tr>" + "".join(f"<th>{_h(c)}</th>" for c in lead + list(PAPER_METRICS)) + "</tr></thead><tbody>"]
    for e, row, flags in zip(entries, values, best):
        cells = [f"<td>{_h(e.name)}</td>"] + ([f"<td>{_h(e.stage or '')}</td>"] if stage else [])
        cells += [_html_num(v, bold=b, title=f"95% CI {_fmt_ci(e.ci(m))}") for m, v, b in zip(PAPER_METRICS, row, flags)]
        parts.append("<tr>" + "".join(cells) + "</tr>")
    parts.append("</tbody></table>")
    theirs = paper_rows(entries)
    if theirs:
        parts.append(f"<h2>The paper's figures</h2><p>{_h(_PAPER_NOTE)}</p>"
                     '<table id="paper"><thead>' + _html_groups(1) + "<tr><th>paper's row</th>"
                     + "".join(f"<th>{_h(c)}</th>" for c in PAPER_METRICS) + "</tr></thead><tbody>")
        parts += ["<tr>" + f"<td>{_h(label)}</td>" + "".join(_html_num(v, bold=False) for v in vals) + "</tr>"
                  for label, vals in theirs]
        parts.append("</tbody></table>")
    parts.append('<h2>Per sequence</h2><p>One table per metric; best method of each sequence in bold.</p>'
                 '<div class="plots">')
    for m in PAPER_METRICS:
        seqs, vals, flags = per_sequence_matrix(entries, m)
        parts.append(f'<div class="cell"><h3>{_h(m)} ({_h(UNITS[m].replace("^2", "²"))})</h3>'
                     f'<table class="per-sequence" data-metric="{_h(m)}"><thead><tr><th>sequence</th>'
                     + "".join(f"<th>{_h(e.name)}</th>" for e in entries) + "</tr></thead><tbody>")
        for s, row, fl in zip(seqs, vals, flags):
            parts.append(f"<tr><td>{_h(s)}</td>" + "".join(_html_num(v, bold=b) for v, b in zip(row, fl)) + "</tr>")
        parts.append("</tbody></table></div>")
    parts.append("</div>")
    parts.append("<h2>Top-down trajectories</h2><p>Ground truth solid, each method dashed after the camera's "
                 "Sim(3) (ATE) alignment; dots mark where each person starts.</p>")
    trajectories = trajectory_pngs(entries, gt_root=gt_root, max_sequences=max_sequences)
    for seq, row in trajectories:
        parts.append(f'<h3>{_h(seq)}</h3><div class="plots">')
        parts += [f'<figure><img class="trajectory" alt="{_h(seq)}: {_h(name)}" src="{_png_uri(png)}">'
                  f"<figcaption>{_h(name)}</figcaption></figure>" for name, png in row]
        parts.append("</div>")
    if len(entries[0].sequences) > len(trajectories):
        parts.append(f"<p>Trajectories shown for the first {len(trajectories)} of {len(entries[0].sequences)} "
                     "sequences (--max-plot-sequences).</p>")
    parts.append("<h2>By camera heuristic</h2>")
    bars = heuristic_bar_pngs(entries)
    if bars:
        parts.append('<div class="plots">' + "".join(
            f'<figure><img class="bars" alt="{_h(m)} by camera heuristic" src="{_png_uri(png)}"></figure>'
            for m, png in bars) + "</div>")
    else:
        parts.append(f"<p>No results file carries the {_h(BAR_FIELD)} breakdown.</p>")
    parts.append("<p>Results files: " + ", ".join(f"{_h(e.name)}: <code>{_h(e.path)}</code>" for e in entries)
                 + "</p></body></html>")
    return "\n".join(parts) + "\n"


def write_board(entries: Sequence[Entry], out: str | Path, *, gt_root: str | Path | None = None,
                max_sequences: int = DEFAULT_MAX_PLOT_SEQUENCES) -> str:
    """Render the board in the format ``out``'s suffix names and write it atomically; returns the format."""
    out = Path(out)
    fmt = FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise HCMInputError(f"--out {out}: expected a name ending in {', '.join(FORMATS)}, "
                            f"got {out.suffix or 'no suffix'!r}")
    if fmt == "markdown":
        text = markdown_board(entries)
    elif fmt == "latex":
        text = latex_board(entries)
    else:
        text = html_board(entries, gt_root=gt_root, max_sequences=max_sequences)
    write_text(out, text)
    return fmt


__all__ = ["Entry", "best_mask", "paper_rows", "check_same_dataset", "heuristic_bar_pngs", "html_board", "latex_board",
           "load_entries", "markdown_board", "read_results", "trajectory_pngs", "write_board"]
