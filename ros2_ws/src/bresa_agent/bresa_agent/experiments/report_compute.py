"""The report's compute section: where a study's training time went, against the floor its updates' matrix
products set at this machine's peak product rate (``bench.flops``).

The one part of ``report.md`` that depends on the machine that renders it (the peak is measured for each
report), which is why the README's block leaves it out.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import yaml

from bresa_agent.config import ConfigError, run_config_from_dict
from bresa_agent.experiments.report_groups import Group
from bresa_agent.experiments.report_tables import markdown_table
from bresa_agent.training.run_records import TIMING_KEYS, read_episodes, seed_dirs


def compute_rows(groups: list[Group], peak_gflops: float) -> list[list[Any]]:
    """Per (setting, method): the finished seeds' decisions, their agent updates (a seed updates from its
    ``learning_starts``-th decision on: each seed's decisions less ``learning_starts``, at least 0) and
    pretraining steps, the updates' product FLOPs (``flops.update_flops`` of the run's config), the floor
    they make at ``peak_gflops`` on one core, the training's wall time (the seeds' ``wall_s``), its parts
    where the seeds timed them (offline data, pretraining, the online updates, the rest:
    ``run_records.TIMING_KEYS``), its multiple of the floor, and how its updates got their gradients (the
    same updates, at other speeds: groups of one study can differ, where a rerun added some). A group
    whose ``config.yaml`` does not load gets a row that says so."""
    from bresa_agent.bench.flops import floor_s, update_flops

    counted: dict[str, tuple[int, int]] = {}
    rows = []
    for g in groups:
        dirs = seed_dirs(g.dir)
        if not dirs:
            continue
        seed_decisions = [int(read_episodes(d).get("decisions", np.zeros(0)).sum()) for d in dirs]  # (empty: 0)
        try:
            run = run_config_from_dict(yaml.safe_load((g.dir / "config.yaml").read_text()))
        except (OSError, yaml.YAMLError, ConfigError, TypeError, KeyError, AttributeError) as exc:
            why = f"config.yaml: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            rows.append([g.setting, g.method, len(dirs), sum(seed_decisions), why, *["-"] * 10])
            continue
        cache_key = yaml.safe_dump({"task": run.task, "env": vars(run.env), "agent": vars(run.agent)})
        if cache_key not in counted:
            counted[cache_key] = update_flops(run)
        update_flop, safety_flop = counted[cache_key]
        updates = sum(max(0, n - run.agent.learning_starts) for n in seed_decisions)
        pretrain = run.agent.pretrain_steps * len(dirs)
        floor = floor_s(updates, pretrain, update_flop, safety_flop, peak_gflops)
        finished = {int(d.name.split("_")[1]) for d in dirs}
        runs = [r for r in g.summary["runs"] if int(r["seed"]) in finished]
        wall = sum(r["wall_s"] for r in runs)
        if all(k in r for r in runs for k in TIMING_KEYS):
            parts = [sum(r[k] for r in runs) for k in TIMING_KEYS]
            parts = [_num(p) for p in (*parts, wall - sum(parts))]
        else:  # trained before the parts were timed
            parts = ["-"] * (len(TIMING_KEYS) + 1)
        rows.append(
            [
                g.setting,
                g.method,
                len(dirs),
                sum(seed_decisions),
                updates,
                pretrain,
                _num((updates * update_flop + pretrain * safety_flop) / 1e12),
                _num(floor),
                _num(wall),
                *parts,
                f"{_num(wall / floor)}x" if floor > 0 else "-",
                _updates(run.agent),
            ]
        )
    return rows


def _updates(agent) -> str:
    """How the SAC and safety updates got their gradients: ``explicit`` where both alike, else each."""
    same = agent.sac_update == agent.safety_update
    return agent.sac_update if same else f"SAC {agent.sac_update}, safety {agent.safety_update}"


def _num(x: float) -> str:
    """A figure to three significant digits, without an exponent for the large ones."""
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def compute_section(groups: list[Group]) -> list[str]:
    """The compute section: what the floor is and how it was measured, then ``compute_rows``' table."""
    from bresa_agent.bench.flops import matmul_peak_gflops

    peak = matmul_peak_gflops()
    md = ["## Compute: where the training time went", ""]
    md += [
        f"Every decision of a training episode from a seed's learning_starts-th on is one agent update (SAC, "
        f"Q_risk, pi_rec) and every offline "
        f"pretraining step one safety update (Q_risk, pi_rec); their matrix products (counted with torch's "
        f"FlopCounterMode for the run's networks and batch) at this machine's peak float32 product rate, "
        f"{peak:.0f} GFLOP/s on one core (measured for this report: `bresa_agent.bench.flops`), are the floor below "
        f"which no implementation trains on one core. The rest of the wall time is the updates' element-wise "
        f"work, the env, the critic's checks and the offline data; a study on W workers takes at least the "
        f"sum of its floors over W. The wall time's parts, where the seeds timed them: collecting (or loading) "
        f"the offline data, pretraining, the online updates, and the rest (the env, the critic's checks, "
        f"logging, checkpoints). (The runs may have trained on another machine, or beside other work.)",
        "",
    ]
    return md + markdown_table(
        [
            "setting",
            "method",
            "seeds",
            "decisions",
            "agent updates",
            "pretraining steps",
            "TFLOP",
            "floor s",
            "train wall s",
            "offline data s",
            "pretraining s",
            "updates s",
            "rest s",
            "wall / floor",
            "updates",
        ],
        compute_rows(groups, peak),
    )
