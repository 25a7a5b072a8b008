"""Validation results: one row per checked quantity, one table, printed and written as Markdown."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

#: How a row is judged: relative error, absolute error, or a lower bound (computed >= reference - tol).
CRITERIA = ("relative", "absolute", "at_least")


@dataclass(frozen=True)
class Check:
    """One compared quantity of a validation case.

    ``criterion`` ``"relative"``: |computed - reference| / |reference| <= tolerance;
    ``"absolute"``: |computed - reference| <= tolerance; ``"at_least"``: computed >= reference - tolerance.
    """

    case: str
    quantity: str
    reference: float
    computed: float
    tolerance: float
    criterion: str = "relative"
    unit: str = ""

    def __post_init__(self):
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion = {self.criterion!r}; allowed: {', '.join(CRITERIA)}")

    @property
    def error(self) -> float:
        """Relative error, absolute error, or shortfall below the bound (negative: margin)."""
        if self.criterion == "relative":
            return abs(self.computed - self.reference) / abs(self.reference)
        if self.criterion == "absolute":
            return abs(self.computed - self.reference)
        return self.reference - self.computed

    @property
    def passed(self) -> bool:
        return math.isfinite(self.computed) and self.error <= self.tolerance


@dataclass(frozen=True)
class CaseResult:
    """A validation case: its rows, its source, the plots it drew and free-text notes."""

    name: str
    source: str
    checks: tuple[Check, ...]
    plots: tuple[Path, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def _format_error(check: Check) -> tuple[str, str]:
    if check.criterion == "relative":
        return f"{100 * check.error:.2g} %", f"{100 * check.tolerance:.2g} %"
    if check.criterion == "absolute":
        return f"{check.error:.3g}", f"{check.tolerance:.3g}"
    if check.error <= 0:
        return f"margin {-check.error:.3g}", f"{check.tolerance:.3g}"
    return f"short by {check.error:.3g}", f"{check.tolerance:.3g}"


def table_rows(results: list[CaseResult]) -> list[list[str]]:
    """Header plus one row per check: case, quantity, reference, computed, error, tolerance, pass."""
    rows = [["case", "quantity", "reference", "computed", "error", "tolerance", "pass"]]
    for result in results:
        for check in result.checks:
            unit = f" {check.unit}" if check.unit else ""
            error, tolerance = _format_error(check)
            rows.append([
                check.case,
                check.quantity,
                f"{check.reference:.6g}{unit}",
                f"{check.computed:.6g}{unit}",
                error,
                tolerance,
                "yes" if check.passed else "NO",
            ])
    return rows


def format_table(results: list[CaseResult]) -> str:
    """The table as aligned plain text."""
    rows = table_rows(results)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_report(results: list[CaseResult], output_dir: Path, title: str = "tiltti validation") -> str:
    """The table as Markdown, then each case's source, notes and plots (paths relative to the report)."""
    rows = table_rows(results)
    lines = [f"# {title}", "", "| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    passed = sum(r.passed for r in results)
    lines += ["", f"{passed} of {len(results)} cases pass.", ""]
    for result in results:
        lines += [f"## {result.name}", "", f"Source: {result.source}", ""]
        lines += [f"- {note}" for note in result.notes]
        if result.notes:
            lines.append("")
        for plot in result.plots:
            relative = Path(plot).resolve().relative_to(output_dir.resolve())
            lines += [f"![{result.name}]({relative.as_posix()})", ""]
    return "\n".join(lines)


def write_markdown(results: list[CaseResult], output_dir: Path, title: str = "tiltti validation") -> Path:
    """Write ``validation.md`` into ``output_dir`` (the plots are already there)."""
    output_dir.mkdir(parents=True, exist_ok=True)
    path = output_dir / "validation.md"
    path.write_text(markdown_report(results, output_dir, title) + "\n")
    return path
