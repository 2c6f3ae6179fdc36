"""Issue 35, step 2's study: both methods on each arena candidate, the defaults but for the layout."""

import dataclasses

from bresa_agent.config import check_files, load_run_config
from bresa_agent.experiments.study_config import load_study


def test_the_arena_study_runs_each_candidate_on_the_defaults():
    study = load_study("nav_arena")
    assert (study.task, study.seeds, study.methods, study.episodes) == ("nav", (0, 1, 2, 3), ("bresa", "baseline"), 120)
    assert [s.name for s in study.settings] == ["bottleneck_a", "bottleneck_b", "bottleneck_c"]
    for setting in study.settings:
        for method in study.methods:
            run, default = study.runs[(setting.name, method)], load_run_config("nav", method)
            assert run.env.layout == f"nav_layout_{setting.name}.yaml"
            check_files(run)  # the layout loads
            assert dataclasses.replace(run, env=default.env) == default  # nothing else departs from the defaults
            assert dataclasses.replace(run.env, layout=default.env.layout) == default.env
