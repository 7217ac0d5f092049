"""A self-contained HTML report: every figure and table of the paper next to ours.

Each section carries the paper's own statement about its figure or table (:data:`PAPER`),
our measured comparison, tables and captioned figures (PNG embedded as base64, so the
page opens offline and fetches nothing); :func:`write_report` adds a table of contents.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from pathlib import Path

from ..core.atomic import atomic_write_text
from ..core.status import ROLLOUT_STATUSES, status_texts

#: What the paper says about each of its figures and tables (its own words, condensed).
PAPER = {
    "fig3": "SPO clearly yields higher attenuation than SO up to approximately omega/lambda_d = 0.4 "
            "(Fig. 3: magnitude plots of SPO and SO when a perturbation occurs).",
    "fig4": "For high frequencies both give the same result; in the mid band the maximum discrepancy "
            "is about 10 dB in favour of SMC; SMCSPO is better below about 0.1 lambda_d (Fig. 4: "
            "magnitude of s/Psi).",
    "fig5": "The optimal gain lambda_d is selected by the genetic algorithm, fitness f = W/(1 + S_e) "
            "with S_e the sum of |s^| (Eqs. 19-20); 500 generations; the slope found is 21.43.",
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
#: Rollout status codes as text (:data:`stewart_dyn.sim.plant.STATUS`).
STATUS_TEXT = status_texts(ROLLOUT_STATUSES)


def _anchor(title: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


def _img(path: Path, caption: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}" '
            f'style="max-width:100%"><figcaption>{html.escape(caption)}</figcaption></figure>')


def _fmt(key: str, v) -> str:
    if key == "status" and isinstance(v, (int, float)) and float(v).is_integer():
        return STATUS_TEXT.get(int(v), str(v))
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _table(rows: list[dict]) -> str:
    if not rows:
        return "<p>(none)</p>"
    head = "".join(f"<th>{html.escape(str(k))}</th>" for k in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(k, v))}</td>" for k, v in r.items()) + "</tr>"
                   for r in rows)
    return f'<div class="scroll"><table><tr>{head}</tr>{body}</table></div>'


def caption_of(path: Path) -> str:
    """A figure's caption from its file name (``fig9_experiment_smc_filtered`` ->
    "fig9 experiment smc filtered")."""
    return Path(path).stem.replace("_", " ")


def section(title: str, paper_key: str | None, figures: Sequence[Path] = (), tables: Sequence[list[dict]] = (),
            notes: str = "", captions: list[str] | None = None) -> str:
    """One report section: the paper's statement, our notes, tables and captioned figures."""
    parts = [f'<h2 id="{_anchor(title)}">{html.escape(title)}</h2>']
    if paper_key:
        parts.append(f'<p class="paper"><b>Paper:</b> {html.escape(PAPER[paper_key])}</p>')
    if notes:
        parts.append(f'<p class="ours"><b>Ours:</b> {html.escape(notes)}</p>')
    parts += [_table(t) for t in tables]
    caps = list(captions) if captions else [caption_of(f) for f in figures]
    parts += [_img(f, c) for f, c in zip(figures, caps)]
    return "\n".join(parts)


def _contents(sections: list[str]) -> str:
    items = re.findall(r'<h2 id="([^"]+)">([^<]+)</h2>', "".join(sections))
    links = "".join(f'<li><a href="#{a}">{t}</a></li>' for a, t in items)
    return f'<nav><h2>Contents</h2><ol>{links}</ol></nav>'


def write_report(path: Path, title: str, sections: list[str], preamble: str = "",
                 links: dict[str, str] | None = None) -> Path:
    """Write the page (atomically); ``links`` (text -> relative file) go under the preamble."""
    style = ("body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;"
             "padding:2px 6px;font-size:85%}.paper{background:#eef3ff;padding:4px}"
             ".ours{background:#eefbe9;padding:4px}.scroll{overflow-x:auto}"
             "figure{margin:0.8em 0}figcaption{font-size:85%;color:#444}")
    extra = "".join(f' <a href="{html.escape(target)}">{html.escape(text)}</a>'
                    for text, target in (links or {}).items())
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
           f"<style>{style}</style></head><body><h1>{html.escape(title)}</h1>"
           f"<p>{html.escape(preamble)}{extra}</p>{_contents(sections)}{''.join(sections)}</body></html>")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, doc)
    return path
