"""A small table model rendered three ways: Markdown, LaTeX (booktabs) and rich.

Rendering is a pure function of the table: no dates, paths or dict-order dependence, so the same
numbers always give the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rich.table import Table as RichTable

MEASURED = "measured here"
PAPER = "reported in the paper"

# metric -> (header, unit, digits, better)
METRICS = {
    "SR1": ("SR1", "%", 1, "up"),
    "SR2": ("SR2", "%", 1, "up"),
    "SR3": ("SR3", "%", 1, "up"),
    "SR4": ("SR4", "%", 1, "up"),
    "SR5": ("SR5", "%", 1, "up"),
    "APE": ("APE", "m", 2, "down"),
    "Time": ("Time", "s", 1, "down"),
}
SPLIT_TITLES = {"id": "ID", "ood": "OOD", "ext": "Extension"}


@dataclass
class Row:
    label: str
    source: str  # MEASURED | PAPER
    cells: dict[str, tuple[float, float | None] | None]  # "id.SR1" -> (mean, std) or None
    note: str = ""


@dataclass
class Table:
    name: str  # file stem, e.g. "table1"
    title: str
    caption: str
    splits: list[str]
    metrics: list[str]
    rows: list[Row] = field(default_factory=list)

    def columns(self) -> list[str]:
        return [f"{s}.{m}" for s in self.splits for m in self.metrics]


def _num(value: float, digits: int) -> str:
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text  # no "-0.0"


def format_cell(cell, metric: str, style: str) -> str:
    """'89.2 ± 0.7' (md/rich) or '$89.2\\pm0.7$' (latex); a missing value is 'n/a' / '--'."""
    if cell is None or cell[0] is None:
        return "--" if style == "latex" else "n/a"
    digits = METRICS[metric][2]
    mean, std = cell
    m = _num(float(mean), digits)
    if std is None:
        return f"${m}$" if style == "latex" else m
    s = _num(float(std), digits)
    return f"${m}\\pm{s}$" if style == "latex" else f"{m} ± {s}"


def _header(metric: str) -> str:
    head, unit, _, better = METRICS[metric]
    return f"{head} ({unit}) {'↑' if better == 'up' else '↓'}"


def to_markdown(t: Table) -> str:
    heads = ["Method", "Source"] + [f"{SPLIT_TITLES[s]} {_header(m)}" for s in t.splits for m in t.metrics]
    lines = [f"**{t.title}.** {t.caption}", "", "| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in t.rows:
        label = r.label + (f" ({r.note})" if r.note else "")
        cells = [format_cell(r.cells.get(c), c.split(".")[1], "md") for c in t.columns()]
        lines.append("| " + " | ".join([label, r.source] + cells) + " |")
    return "\n".join(lines) + "\n"


def _tex_escape(text: str) -> str:
    for a, b in (("\\", "\\textbackslash{}"), ("&", "\\&"), ("%", "\\%"), ("_", "\\_"), ("#", "\\#"), ("$", "\\$")):
        text = text.replace(a, b)
    return text.replace("ψ", "$\\psi$").replace("±", "$\\pm$")


def to_latex(t: Table) -> str:
    n = len(t.metrics)
    spec = "ll" + "c" * (n * len(t.splits))
    group = " & ".join(f"\\multicolumn{{{n}}}{{c}}{{\\textbf{{{SPLIT_TITLES[s]}}}}}" for s in t.splits)
    rules = "".join(f"\\cmidrule(lr){{{3 + i * n}-{2 + (i + 1) * n}}}" for i in range(len(t.splits)))

    def head(m: str) -> str:
        h, unit, _, better = METRICS[m]
        unit_tex = "\\%" if unit == "%" else unit
        sub = f"SR$_{h[2:]}$" if h.startswith("SR") else h
        arrow = "\\uparrow" if better == "up" else "\\downarrow"
        return f"{sub} ({unit_tex}) ${arrow}$"

    heads = " & ".join(head(m) for _ in t.splits for m in t.metrics)
    out = [
        "\\begin{table}[t]",
        "\\centering",
        "\\small",
        f"\\begin{{tabular}}{{{spec}}}",
        "\\toprule",
        f" & & {group} \\\\",
        rules,
        f"\\textbf{{Method}} & Source & {heads} \\\\",
        "\\midrule",
    ]
    last_source = None
    for r in t.rows:
        if last_source is not None and r.source != last_source and t.name == "table1":
            out.append("\\midrule")
        last_source = r.source
        label = _tex_escape(r.label + (f" ({r.note})" if r.note else ""))
        cells = [format_cell(r.cells.get(c), c.split(".")[1], "latex") for c in t.columns()]
        out.append(" & ".join([label, "measured" if r.source == MEASURED else "paper"] + cells) + " \\\\")
    out += [
        "\\bottomrule",
        "\\end{tabular}",
        f"\\caption{{{_tex_escape(t.caption)}}}",
        f"\\label{{tab:{t.name}}}",
        "\\end{table}",
    ]
    return "\n".join(out) + "\n"


def to_rich(t: Table) -> RichTable:
    rt = RichTable(title=t.title, caption=t.caption)
    rt.add_column("Method")
    rt.add_column("Source")
    for s in t.splits:
        for m in t.metrics:
            rt.add_column(f"{SPLIT_TITLES[s]} {_header(m)}", justify="right")
    for r in t.rows:
        style = None if r.source == MEASURED else "dim"
        label = r.label + (f" ({r.note})" if r.note else "")
        rt.add_row(label, r.source, *[format_cell(r.cells.get(c), c.split(".")[1], "md") for c in t.columns()], style=style)
    return rt
