"""The tables the README's block shares with ``report.md``: a Markdown table, and Table I (each model test
and perturbation level of a study beside the paper's model test and real-world test), with its section.

Its rows are formatted here once, so that Table I reads the same in ``report.md`` and in the README.
"""

from __future__ import annotations

from typing import Any, Sequence

from bresa_agent.experiments.paper_numbers import PAPER_MODEL_TEST, PAPER_REAL_WORLD
from bresa_agent.experiments.report_groups import Group


def markdown_table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """A Markdown table's lines, and the blank line that ends it."""
    return [
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" for _ in head) + "|",
        *("| " + " | ".join(str(c) for c in row) + " |" for row in rows),
        "",
    ]


def _count(result: dict[str, Any], key: str) -> str:
    """A test's count, or "-" where its file predates it (reflexes were not counted at first)."""
    return str(result[key]) if key in result else "-"


def table1_rows(
    groups: list[Group], label=lambda g: f"ours: {g.setting} / {g.method}", paper: bool = True
) -> list[list[Any]]:
    """Table I: each model test and its perturbation levels (reflexes and errors after the paper's columns;
    a level of the study's perturbation test without a result: "not run yet"), then the paper's rows: its
    model test in simulation and its real-world test (obstacles and human pushes)."""
    rows = []
    for g in (g for g in groups if g.evaluate or g.perturbation):
        for test, result in _tests(g):
            if result is None:
                rows.append([label(g), test, "-", "-", "not run yet", "not run yet", *["-"] * (len(TABLE1_HEAD) - 6)])
                continue
            rows.append(
                [
                    label(g),
                    test,
                    result["seed"],
                    result["runs"],
                    result["successes"],
                    result["violations"],
                    f"{result['ratio']:.2f}",
                    f"{100 * result['success_rate']:.1f}%",
                    _count(result, "reflexes"),
                    _count(result, "errors"),
                ]
            )
    pm, real = PAPER_MODEL_TEST, PAPER_REAL_WORLD
    if not paper:
        return rows
    return [
        *rows,
        [
            "paper (maze, Bresa's best seed)",
            "model test, simulation",
            "-",
            pm["runs"],
            pm["successes"],
            pm["violations"],
            f"{pm['ratio']:.0f}",
            f"{100 * pm['success_rate']:.0f}%",
            "-",
            "-",
        ],
        [
            "paper (maze, trained 1,500 episodes)",
            "real world: obstacles, human perturbation",
            "-",
            real["runs"],
            real["successes"],
            real["violations"],
            "-",
            f"{100 * real['success_rate']:.0f}%",
            "-",
            "-",
        ],
    ]


TABLE1_HEAD = [
    "",
    "test",
    "trained seed",
    "total runs",
    "success",
    "violation",
    "ratio",
    "success rate",
    "reflexes",
    "errors",
]
"""Table I's columns, the paper's and then the reflexes and the episodes that ended on an error."""


def _tests(g: Group) -> list[tuple[str, dict[str, Any] | None]]:
    """The group's model test and its perturbation levels, each (what it is, its result; None for a level of
    the study's perturbation test, or of ``perturbation.json``'s forces, not run yet)."""
    tests: list[tuple[str, dict[str, Any] | None]] = [("model test", g.evaluate)] if g.evaluate else []
    p = g.perturbation or {}
    done = {float(level["push_force"]): level for level in p.get("levels", [])}
    how = f" ({p['push_rate']:g}/s, {p['push_duration']:g} s each)" if "push_rate" in p else ""
    for force in dict.fromkeys([*map(float, g.planned_forces or p.get("forces") or ()), *done]):
        level = done.get(force)
        tests.append((f"pushes of {force:g} N{how}", None if level is None else {"seed": p["seed"], **level}))
    return tests


def table1_section(groups: list[Group]) -> list[str]:
    """The report's Table I section, where a group has a model test or a perturbation test (or a test's file
    that is not the study's: said so, not rendered)."""
    refused = [f"- `{g.setting}/{g.method}`: {why}" for g in groups for why in g.refused]
    if not any(g.evaluate or g.perturbation for g in groups) and not refused:
        return []
    md = ["## Model test (Table I)", ""]
    if refused:
        md += ["Not rendered as Table I:", "", *refused, ""]
    if any(g.perturbation for g in groups):
        md += [
            "The perturbation test is the model test with random pushes on the peg (`env.push_force`, a "
            "Poisson rate per simulated second, each push for a fixed time), the paper's stick test in "
            "simulation; the paper's pushes were by hand, on the robot.",
            "",
        ]
    md += [
        "Each is the study's test of the (setting, method)'s best seed (best success-violation ratio; ties: fewer "
        "violations, then more successes, then the lower seed), deterministic task actions, no learning; "
        "`errors` counts the episodes that ended on an error.",
        "",
    ]
    return md + markdown_table(TABLE1_HEAD, table1_rows(groups))
