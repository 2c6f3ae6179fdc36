"""The benchmark runs kept in ``results/bench/`` are each cited by path in ``docs/``, every such path cited
exists, and what the docs say of the typed messages' rerun (``graph_interfaces.json``) is what its figures
say (docs/graph_benchmarks.md's targets)."""

import json
import math
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[4]
BENCH = ROOT / "results" / "bench"
DOCS = ROOT / "docs"

TARGETS = {  # docs/graph_benchmarks.md's table: the figure, whether it must be under (or at least) the value
    "period_error_p99_ms": ("under", 0.5),
    "reflex_latency_p99_ms": ("under", 2.0),
    "lockstep_realtime_factor": ("at least", 2.0),
}


def _docs() -> dict[str, str]:
    return {path.name: path.read_text() for path in sorted(DOCS.glob("*.md"))}


def test_every_kept_bench_run_is_cited_and_every_cited_one_is_kept():
    docs = _docs()
    kept = {path.name for path in BENCH.glob("*.json")}
    assert {"executor.json", "graph_interfaces.json"} <= kept
    for name in sorted(kept):
        assert any(f"results/bench/{name}" in text for text in docs.values()), f"no doc cites results/bench/{name}"
    cited = {m for text in docs.values() for m in re.findall(r"results/bench/([\w.-]+\.json)", text)}
    assert cited <= kept, f"docs cite results/bench files that are not there: {sorted(cited - kept)}"
    for doc in ("interfaces.md", "graph_benchmarks.md"):  # the typed graph's page and the benchmarks' page
        assert "results/bench/graph_interfaces.json" in docs[doc], doc


def _misses(result: dict, figure: str) -> bool:
    kind, target = TARGETS[figure]
    value = result[figure]
    return not math.isfinite(value) or (value >= target if kind == "under" else value < target)


def test_the_typed_rerun_is_as_the_docs_say():
    """One alternating series (typed, std_msgs, typed): no typed run worse than the std_msgs run by more than
    the typed runs differ from each other, on each targeted figure; every run missed every target."""
    record = json.loads((BENCH / "graph_interfaces.json").read_text())
    assert {"command", "date", "series", "host", "runs"} <= set(record)
    runs = record["runs"]
    assert all(run["code"] and run["contract"] for run in runs)
    typed = [run["result"] for run in runs if "bresa_interfaces" in run["contract"]]
    (std,) = [run["result"] for run in runs if "std_msgs" in run["contract"]]
    assert len(typed) == 2 and len(runs) == 3
    for figure, (kind, _) in TARGETS.items():
        spread = abs(typed[0][figure] - typed[1][figure])
        worse = [t[figure] - std[figure] if kind == "under" else std[figure] - t[figure] for t in typed]
        assert max(worse) <= spread, figure
        assert all(_misses(result, figure) for result in (*typed, std)), figure
