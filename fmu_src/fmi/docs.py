"""documentation/index.html of an FMU, from its declared variables (build time only)."""
from __future__ import annotations

import html

from .variables import UNITS


def _cell(x) -> str:
    return f"<td>{html.escape('' if x is None else str(x))}</td>"


def page(title: str, description: str, model_text: str, variables, figures: list[str],
         contract: str, unit_map: str = "") -> str:
    rows = "\n".join(
        "<tr>" + "".join(_cell(x) for x in (
            v.name, v.causality, v.variability, v.type, v.unit if v.type == "Real" else "",
            v.start, v.min, v.max, v.nominal, v.description,
            " ".join(v.depends) if v.causality == "output" else "")) + "</tr>"
        for v in variables)
    units = "\n".join(
        f"<tr><td>{html.escape(u)}</td><td>{html.escape(' '.join(f'{k}^{e}' for k, e in UNITS[u].items()) or '-')}</td></tr>"
        for u in sorted({v.unit for v in variables if v.type == "Real"}))
    figs = "\n".join(f'<figure><img src="{f}" alt="{f}" style="max-width:100%">'
                     f"<figcaption>{f}</figcaption></figure>" for f in figures)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title></head><body>
<h1>{html.escape(title)}</h1>
<p>{html.escape(description)}</p>
<h2>Model</h2>
{model_text}
{unit_map}
<h2>Variables</h2>
<table border="1" cellpadding="3"><tr><th>name</th><th>causality</th><th>variability</th>
<th>type</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>nominal</th>
<th>description</th><th>depends directly on</th></tr>
{rows}
</table>
<h2>Units</h2>
<table border="1" cellpadding="3"><tr><th>unit</th><th>SI base units</th></tr>
{units}
</table>
<h2>Call order and errors</h2>
{contract}
<h2>Figures</h2>
{figs or "<p>(build the figures with <code>frogslider figures</code>)</p>"}
</body></html>
"""
