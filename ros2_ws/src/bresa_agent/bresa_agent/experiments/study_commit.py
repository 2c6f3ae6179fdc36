"""``bresa study --results DIR [--commit]``: a study's finished seeds kept in a results folder, with git.

After every finished job the study directory is exported into DIR (``results_export``: the small files a
report is made of) and, with ``--commit``, that folder alone is committed, so a long study keeps its
finished seeds in the repository as they come. The same folder is where a study resumed on a fresh
``--out`` (another machine, a fresh clone) takes its finished seeds from.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import yaml

from bresa_agent.config import ConfigError
from bresa_agent.experiments.results_export import (
    code_version,
    commit_results,
    export_study,
    finished_rows,
    git_toplevel,
    import_finished,
    regenerate_hypotheses,
    regenerate_readme,
)
from bresa_agent.experiments.study_config import Study
from bresa_agent.experiments.study_outputs import StudyGroup
from bresa_agent.out_dir import check_out_dir
from bresa_agent.training.run_records import read_record


class ResultsFolder:
    """``--results DIR [--commit]``: every finished job's results exported into DIR (``results_export``),
    with ``commit`` each export committed (that folder alone); a study resumed on a fresh ``--out`` (another
    machine, a fresh clone) counts the seeds of DIR as finished and copies them in, rather than training
    them again. A model test needs its best seed's checkpoint, which DIR does not hold: where the study
    directory lacks it, the study says so and trains that seed again first (seeded: its episodes are
    those of the results; on another machine's floating point they may differ, and the retrained seed's
    row replaces the results' one)."""

    def __init__(self, study: Study, folder: Path, commit: bool, out: Path):
        self.study, self.folder, self.commit, self.out = study, Path(folder), commit, Path(out)
        self.code = code_version()
        self.name = str(self.folder)
        """How commit messages name the folder: its path in its git work tree (results/maze_main)."""

    def check(self, groups: dict[tuple[str, str], StudyGroup]) -> None:
        """ConfigError before anything is written: DIR is the study directory, unwritable, another study's,
        of another config, or (``commit``) not in a git work tree."""
        if self.folder.absolute() == self.out.absolute():
            raise ConfigError(f"--results {self.folder} is the --out directory; the results are a folder of their own")
        check_out_dir(self.folder, "--results")
        if self.commit:
            top = git_toplevel(self.folder)
            self.name = os.path.relpath(self.folder.absolute(), top)
        if (self.folder / "study.yaml").is_file():
            theirs = (read_record(self.folder / "study.yaml", yaml.safe_load) or {}).get("study")
            if theirs != self.study.name:
                raise ConfigError(f"--results {self.folder} holds study {theirs!r}, not {self.study.name!r}")
        for g in groups.values():
            g.check_results(self.folder / g.setting.name / g.method)

    def take(self, groups: dict[tuple[str, str], StudyGroup], before: dict[str, Any]) -> dict[str, Any]:
        """Copy the finished seeds of DIR that the study directory lacks (and has no checkpoint of: that seed
        resumes from it) into it; returns the study record to resume (DIR's where ``--out`` has none)."""
        for g in groups.values():
            src = self.folder / g.setting.name / g.method
            rows = {
                s: r
                for s, r in finished_rows(src).items()
                if s in self.study.seeds
                and r.get("episodes") == g.run.episodes
                and s not in g.rows
                and not (g.dir / f"seed_{s}" / "checkpoint.pt").is_file()
            }
            import_finished(src, g.dir, sorted(rows))
            g.rows.update(rows)
            g.source = src
            g.taken.update(rows)
        if not before and (self.folder / "study.json").is_file():  # its earlier runs' records and wall times
            before = read_record(self.folder / "study.json", json.loads)
        return before if isinstance(before, dict) and isinstance(before.get("jobs", []), list) else {}

    def keep(self, what: str, say) -> None:
        """Export the study directory into DIR (and commit it, ``what`` naming the job); a failure is said in
        one line and the study goes on (the next job's export tries again)."""
        try:
            export_study(self.out, self.folder, self.code)
            if self.commit:
                generated = []
                for regenerate in (regenerate_readme, regenerate_hypotheses):
                    path, why = regenerate(self.folder)
                    if why:
                        say(why)
                    generated += [path] if path else []
                commit_results(self.folder, f"{self.name}: {what}", also=generated)
        except (ValueError, OSError, RuntimeError, subprocess.SubprocessError) as exc:  # (ConfigError: a ValueError)
            say(f"results of {what} not {'committed' if self.commit else 'exported'} to {self.folder}: {exc}")
