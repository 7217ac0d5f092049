"""A self-contained HTML report: every figure and table of the paper next to ours."""

from __future__ import annotations

import base64
import html
from pathlib import Path

#: What the paper says about each of its figures and tables (its own words, condensed).
PAPER = {
    "fig3": "SPO clearly yields higher attenuation than SO up to approximately omega/lambda_d = 0.4.",
    "fig4": "For high frequencies both give the same result; in the mid band the maximum discrepancy "
            "is about 10 dB in favour of SMC; SMCSPO is better below about 0.1 lambda_d.",
    "fig6": "Reference trajectory: a combination of roll and translation (position and velocity).",
    "fig7": "Simulation of SMCSPO: tracking is 'so good', no chattering in the input, the estimated "
            "perturbation is similar to the actual nonlinear term.",
    "fig8": "Compensating the estimated perturbation (beta) improves the position error.",
    "fig9": "Experiment, SMC: initial error within about 15 mm, about 8 mm during the roll motion; "
            "chattering in the input.",
    "fig10": "Experiment, SMCSPO: errors within about 1-2 mm, less control activity.",
    "table1": "omega_n 13.0-16.0 rad/s, zeta 0.7-0.8; M_TL 73.7-103.3 kg, C_TL 1771-2170 N s/m.",
    "table2": "k1/eps_o = 60, k2/k1 = 20, alpha3 = 2.58, K/eps_s = 20, c = 20, B_eq = 2000, M_eq = 100.",
}


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" style="max-width:100%">'


def _table(rows: list[dict]) -> str:
    if not rows:
        return "<p>(none)</p>"
    head = "".join(f"<th>{html.escape(str(k))}</th>" for k in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in r.values()) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def section(title: str, paper_key: str | None, figures: list[Path] = (), tables: list[list[dict]] = (),
            notes: str = "") -> str:
    """One report section: the paper's statement, our figures and tables, our notes."""
    parts = [f"<h2>{html.escape(title)}</h2>"]
    if paper_key:
        parts.append(f'<p class="paper"><b>Paper:</b> {html.escape(PAPER[paper_key])}</p>')
    if notes:
        parts.append(f'<p class="ours"><b>Ours:</b> {html.escape(notes)}</p>')
    parts += [_table(t) for t in tables]
    parts += [_img(f) for f in figures]
    return "\n".join(parts)


def write_report(path: Path, title: str, sections: list[str], preamble: str = "") -> Path:
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;"
             "padding:2px 6px;font-size:90%}.paper{background:#eef3ff;padding:4px}"
             ".ours{background:#eefbe9;padding:4px}")
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
           f"<style>{style}</style></head><body><h1>{html.escape(title)}</h1>"
           f"<p>{html.escape(preamble)}</p>{''.join(sections)}</body></html>")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(doc)
    return path
