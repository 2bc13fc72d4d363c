"""The validation folder: ``claims.json``, the scenarios it links to, the figures and ``index.html``.

The page is self-contained like the report's: the style inline, no scripts, images and scenario
files by relative name in the same folder. Without matplotlib the page is written without its
figures and says so (``figures_note``); ``claims.json`` is the same either way.
"""

from __future__ import annotations

import html
import json
import shutil
from collections.abc import Mapping
from pathlib import Path

from wmr_mj.outputs.atomic import atomic_path, write_text
from wmr_mj.outputs.report import ReportError
from wmr_mj.resources import scenario_dir
from wmr_mj.validate.claims import AUDIT
from wmr_mj.validate.document import AS_PRINTED

CLAIMS_NAME = "claims.json"
PAGE_NAME = "index.html"
_STYLE = ("body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}"
          "img{max-width:100%;border:1px solid #ddd}table{border-collapse:collapse;margin:0.5em 0}"
          "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top;font-size:90%}"
          ".holds{color:#060}.holds-with-a-stated-change{color:#850}.does-not-hold{color:#a00}"
          ".cannot-be-tested-here{color:#666}.miss{color:#a00}figure{margin:1.5em 0}")


def _value(v) -> str:
    return "-" if v is None else f"{v:.4g}" if isinstance(v, float) else html.escape(str(v))


def _evidence_table(evidence: list[Mapping]) -> str:
    rows = []
    for e in evidence:
        scenario = html.escape(e["run"])
        if e["link"]:
            scenario = f'<a href="{html.escape(e["link"])}">{scenario}</a>'
        seeds = ", ".join("scenario's" if s is None else str(s) for s in e["seeds"])
        share = "" if len(e["values"]) <= 1 else f" on {e['share']:.0%} of seeds"
        rows.append(f"<tr><td>{html.escape(e['group'])}</td><td>{scenario}</td><td>{html.escape(e['metric'])}</td>"
                    f"<td>{', '.join(_value(v) for v in e['values'])}</td><td>{html.escape(e['op'])} {e['threshold']:g}{share}</td>"
                    f"<td>{seeds}</td><td class=\"{'' if e['passed'] else 'miss'}\">{'pass' if e['passed'] else 'miss'}</td></tr>")
    return ("<table><tr><th>form</th><th>run</th><th>metric</th><th>value</th><th>threshold</th><th>seeds</th>"
            "<th></th></tr>" + "".join(rows) + "</table>")


def _claim_section(entry: Mapping) -> str:
    parts = [f'<h3 id="{html.escape(entry["id"])}">{html.escape(entry["id"])} ({html.escape(entry["where"])})</h3>',
             f"<blockquote>{html.escape(entry['quote'])}</blockquote>"]
    if entry["changes"]:
        parts.append("<p>Changes tried, in order (" + html.escape(AS_PRINTED) + " first): "
                     + "; ".join(f"{i + 1}. {html.escape(c)}" for i, c in enumerate(entry["changes"])) + "</p>")
    for plant, judged in entry["plants"].items():
        word = judged["verdict"]
        line = f'<p><b>{html.escape(plant)}</b>: <span class="{word.replace(" ", "-")}"><b>{html.escape(word)}</b></span>'
        if judged["change"]:
            line += f": {html.escape(judged['change'])}"
        if judged["reason"]:
            line += f": {html.escape(judged['reason'])}"
        parts.append(line + "</p>")
        if judged["evidence"]:
            parts.append(_evidence_table(judged["evidence"]))
    return "".join(parts)


def _summary_table(document: Mapping) -> str:
    head = "<tr><th>claim</th><th>where</th>" + "".join(f"<th>{html.escape(p)}</th>" for p in document["plants"]) + "</tr>"
    rows = []
    for entry in document["claims"]:
        cells = "".join(f'<td class="{entry["plants"][p]["verdict"].replace(" ", "-")}">'
                        f'{html.escape(entry["plants"][p]["verdict"])}</td>' for p in document["plants"])
        rows.append(f'<tr><td><a href="#{html.escape(entry["id"])}">{html.escape(entry["id"])}</a></td>'
                    f"<td>{html.escape(entry['where'])}</td>{cells}</tr>")
    return "<table>" + head + "".join(rows) + "</table>"


def _copy_scenarios(document: Mapping, out_dir: Path) -> list[Path]:
    names = sorted({e["scenario"] for entry in document["claims"] for judged in entry["plants"].values()
                    for e in judged["evidence"] if e["scenario"] != AUDIT})
    written = []
    (out_dir / "scenarios").mkdir(parents=True, exist_ok=True)
    for name in names:
        target = out_dir / "scenarios" / f"{name}.yaml"
        with atomic_path(target) as temporary:
            shutil.copyfile(scenario_dir() / f"{name}.yaml", temporary)
        written.append(target)
    return written


def write_validation(document: Mapping, results: Mapping, out_dir: Path) -> tuple[list[Path], str]:
    """Write the folder; returns the files written and a note on the figures ("" when all were drawn)."""
    from wmr_mj.validate.figures import write_figures

    out_dir.mkdir(parents=True, exist_ok=True)
    written = [write_text(out_dir / CLAIMS_NAME, json.dumps(document, indent=1) + "\n")]
    written += _copy_scenarios(document, out_dir)
    try:
        figures, note = write_figures(results, out_dir), ""
    except ReportError as err:  # no matplotlib: the page without its figures
        figures, note = [], f"figures left out: {err.lines[0]}"
    written += [out_dir / name for name, _ in figures]
    form = "reduced (CI) form" if document["reduced"] else "full form"
    wall = sum(document["wall_time"].values())
    body = (f"<p>{html.escape(document['paper'])}</p><p>{form}; {document['seeds']} seeds per seed study; "
            f"plants {', '.join(document['plants'])}; run time {wall:.0f} s. Verdicts: "
            f"{' / '.join(document['vocabulary'])}, computed from the values against the thresholds of "
            f"wmr_mj/validate/claims.py (a claim holds as printed, or with the first change whose tests all pass).</p>"
            f"<h2>Verdicts</h2>{_summary_table(document)}"
            "<h2>Figures 3, 5, 6 of the paper</h2>"
            + (f"<p>{html.escape(note)}</p>" if note else "")
            + "".join(f'<figure><img src="{html.escape(name)}" alt="{html.escape(caption)}">'
                      f"<figcaption>{html.escape(caption)}</figcaption></figure>" for name, caption in figures)
            + "<h2>Claims and evidence</h2>" + "".join(_claim_section(entry) for entry in document["claims"]))
    page = (f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>wmr-mj validate</title>'
            f"<style>{_STYLE}</style></head><body><h1>The paper's claims in physics</h1>{body}</body></html>\n")
    written.append(write_text(out_dir / PAGE_NAME, page))
    return written, note
