"""Extract the paper's table values from its LaTeX source into tests/fixtures/paper_tables.json.

A second, machine-made transcription of Tables 1-3 (numbers and row labels only), against
which tests/test_report.py checks the hand-typed lucid_cli/report/paper.py cell by cell.

    python tools/paper_values.py [../shared/paper/lucid_paper.tex]
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PM = re.compile(r"\$(-?[\d.]+)\\pm(-?[\d.]+)\$")


def tables(tex: str) -> list[dict[str, list[list[float]]]]:
    """Every tabular with +- cells, in source order: {row label: [[mean, std], ...]}."""
    out = []
    for body in re.findall(r"\\begin\{tabular\}.*?\\end\{tabular\}", tex, flags=re.S):
        rows: dict[str, list[list[float]]] = {}
        for row in body.split("\\\\"):
            cells = PM.findall(row)
            if not cells:
                continue
            head = PM.split(row)[0]
            label = re.sub(r"\\(textbf|emph)\{([^}]*)\}", r"\2", head)
            label = re.sub(r"\\noalign\{[^}]*\}|\\hline|\\midrule|\[[^]]*\]|&", "", label).strip()
            rows[label] = [[float(m), float(s)] for m, s in cells]
        if rows:
            out.append(rows)
    return out


def main(argv: list[str]) -> None:
    src = Path(argv[0]) if argv else ROOT.parent / "shared" / "paper" / "lucid_paper.tex"
    found = tables(src.read_text())
    if len(found) != 3:
        sys.exit(f"{src}: expected the paper's 3 result tables, found {len(found)}")
    names = ("table1", "table2", "table3")
    dest = ROOT / "tests" / "fixtures" / "paper_tables.json"
    dest.write_text(json.dumps(dict(zip(names, found)), indent=1) + "\n")
    print(f"wrote {dest.relative_to(ROOT)}: " + ", ".join(f"{n} {len(t)} rows" for n, t in zip(names, found)))


if __name__ == "__main__":
    main(sys.argv[1:])
