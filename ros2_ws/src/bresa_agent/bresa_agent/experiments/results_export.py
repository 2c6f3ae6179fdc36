"""``bresa results export STUDY_DIR --to results/<study>``: a study's results as the repository keeps them.

A study directory (``bresa study ... --out runs/X``) holds checkpoints, replay buffers and the offline
tuples; ``results/<study>/`` holds only the small files a report is made of, in the same layout::

    study.yaml, study.json           the study and its record (jobs, wall times, hosts, the code that ran)
    provenance.json                  the code that ran (git commit, ``git describe --dirty``), the date, the CPU
    <setting>/<method>/config.yaml, layout.json
    <setting>/<method>/summary.json  its rows: the finished seeds only (those with an episodes.csv)
    <setting>/<method>/seed_<k>/episodes.csv, offline.json (and summary.json, violations.csv where a seed
                                     has them); on nav, the lowest seed's trajectories/episode_<n>*.csv
                                     (one seed's: a lower seed exported later replaces a higher one's)
    <setting>/<method>/evaluate*.json, perturbation.json, evaluate*/{episodes.csv,meta.json}
                                     the model test and the perturbation test, their episodes

Every file is written atomically. A seed that the destination holds and the source does not (a study
resumed elsewhere, exported from a directory that never had it) stays, so an export never loses a
finished seed; a destination with another config is refused. ``bresa study --results DIR [--commit]``
exports after every finished job (and commits the folder), and resumes from it: see ``bresa_agent.experiments.study``.
``bresa report results/<study>`` makes every table and figure from these files.
"""

from __future__ import annotations

import argparse
import json
import platform
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from bresa_agent import atomic
from bresa_agent.config import ConfigError, load_saved_run
from bresa_agent.out_dir import check_out_dir, config_differences, keep_saved

STUDY_FILES = ("study.yaml", "study.json")
GROUP_FILES = ("config.yaml", "layout.json")
SEED_FILES = ("episodes.csv", "offline.json", "summary.json", "violations.csv")
"""Of a finished seed, where it has them (``violations.csv``: nav seeds only, those trained since it existed)."""
TEST_FILES = ("episodes.csv", "meta.json")
"""Of a model test's folder (``evaluate/``, ``evaluate_push_force5/``): not its recorded trajectories."""
GIT_TIMEOUT_S = 30.0


def cpu_model() -> str:
    """This machine's CPU model (``/proc/cpuinfo``'s model name, else ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git(where: Path, *args: str) -> subprocess.CompletedProcess:
    # --no-optional-locks: reading another checkout's state (describe --dirty) never writes its index
    return subprocess.run(
        ["git", "--no-optional-locks", "-C", str(where), *args],
        capture_output=True,
        text=True,
        timeout=GIT_TIMEOUT_S,
        check=False,
    )


def code_version(where: Path | None = None) -> dict[str, Any]:
    """The git commit and ``git describe --always --dirty`` of the repository holding ``where`` (default:
    this code's), with the host and its CPU; commit None outside a git checkout (an installed tree)."""
    where = Path(where if where is not None else __file__).absolute()
    where = where if where.is_dir() else where.parent
    try:
        commit, describe = _git(where, "rev-parse", "HEAD"), _git(where, "describe", "--always", "--dirty")
        ok = commit.returncode == 0 and describe.returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    return {
        "commit": commit.stdout.strip() if ok else None,
        "describe": describe.stdout.strip() if ok else None,
        "host": socket.gethostname(),
        "cpu": cpu_model(),
    }


def finished_rows(group_dir: Path) -> dict[int, dict[str, Any]]:
    """The summary rows of a (setting, method) directory whose seed has its ``episodes.csv``, by seed."""
    path = Path(group_dir) / "summary.json"
    if not path.is_file():
        return {}
    from bresa_agent.training.run_records import read_record

    summary = read_record(path, json.loads)
    runs = summary.get("runs") if isinstance(summary, dict) else None
    if not isinstance(runs, list) or not all(isinstance(r, dict) and isinstance(r.get("seed"), int) for r in runs):
        raise ConfigError(f"{path} is not a run summary (no list of runs with seeds)")
    return {r["seed"]: r for r in runs if (Path(group_dir) / f"seed_{r['seed']}" / "episodes.csv").is_file()}


def group_dirs(study_dir: Path) -> list[Path]:
    """The ``<setting>/<method>`` directories of a study directory (those with a ``summary.json``)."""
    return sorted(p.parent for p in Path(study_dir).glob("*/*/summary.json") if p.parent.parent.name != "offline")


def _copy(src: Path, dst: Path, written: list[Path]) -> None:
    """``src`` to ``dst`` atomically, unless ``dst`` holds the same bytes already."""
    data = src.read_bytes()
    if not (dst.is_file() and dst.read_bytes() == data):
        atomic.write_bytes(dst, data)
    written.append(dst)


def same_config(a: Path, b: Path) -> list[str]:
    """The dotted keys in which the run configs ``a`` and ``b`` (``config.yaml`` files) differ in what they
    learn (not in how they compute it: ``KEPT_ON_RESUME``)."""
    first, second = load_saved_run(a), load_saved_run(b)
    return config_differences(first, keep_saved(first, second, lambda key: False))


def check_same_run(src: Path, dst: Path, flag: str) -> None:
    """ConfigError where the (setting, method) folders ``src`` and ``dst`` hold runs of another config, or of
    another layout or scene (``layout.json``): their seeds would not be of one run."""
    if (
        (dst / "config.yaml").is_file()
        and (src / "config.yaml").is_file()
        and (differ := same_config(dst / "config.yaml", src / "config.yaml"))
    ):
        raise ConfigError(
            f"{dst} holds a run with another config than {src} (in {', '.join(differ)}); choose another {flag}"
        )
    if (
        (dst / "layout.json").is_file()
        and (src / "layout.json").is_file()
        and (dst / "layout.json").read_text() != (src / "layout.json").read_text()
    ):
        raise ConfigError(
            f"{dst} holds a run of another maze layout or scene than {src} (layout.json); choose another {flag}"
        )


def model_test_files(group_dir: Path) -> list[Path]:
    """A group's model-test and perturbation-test JSON and their episodes (``TEST_FILES``)."""
    group_dir = Path(group_dir)
    files = [
        *group_dir.glob("evaluate*.json"),
        *([group_dir / "perturbation.json"] * (group_dir / "perturbation.json").is_file()),
    ]
    for folder in group_dir.glob("evaluate*"):
        if folder.is_dir():
            files += [folder / name for name in TEST_FILES if (folder / name).is_file()]
    return sorted(files)


def keep_one_seeds_trajectories(dst: Path) -> None:
    """Remove from the exported (setting, method) ``dst`` the recorded trajectories (``trajectory_files``'
    ``episode_*.csv``) of every seed but the lowest that has them: seeds finish out of order (two workers),
    and a lower seed exported after a higher one replaces its trajectories rather than joining them, so the
    results hold one seed's whatever the order (``git add`` of the folder stages the removal)."""
    held = sorted(
        (
            d
            for d in Path(dst).glob("seed_*/trajectories")
            if d.parent.name[5:].isdigit() and any(d.glob("episode_*.csv"))
        ),
        key=lambda d: int(d.parent.name.split("_")[1]),
    )
    for folder in held[1:]:
        for path in folder.glob("episode_*.csv"):
            path.unlink()
        if not any(folder.iterdir()):
            folder.rmdir()


def _export_group(src: Path, dst: Path, written: list[Path]) -> int:
    """One (setting, method): its config, its finished seeds (with those only ``dst`` holds), its tests;
    returns the number of seeds in ``dst``'s summary."""
    rows = {**finished_rows(dst), **finished_rows(src)}  # the source's rows win; the destination's others stay
    for name in GROUP_FILES:
        if (src / name).is_file():
            _copy(src / name, dst / name, written)
    for seed in finished_rows(src):
        for name in SEED_FILES:
            if (src / f"seed_{seed}" / name).is_file():
                _copy(src / f"seed_{seed}" / name, dst / f"seed_{seed}" / name, written)
    from bresa_agent.experiments.report_nav import trajectory_files  # (Fig. 7's: one seed's, results stay small)

    for path in trajectory_files(src, json.loads((src / "summary.json").read_text()).get("task"), sorted(rows)):
        _copy(src / path, dst / path, written)
    keep_one_seeds_trajectories(dst)
    for path in model_test_files(src):
        _copy(path, dst / path.relative_to(src), written)
    summary = json.loads((src / "summary.json").read_text())
    summary.pop("failed", None)  # a failure is the study directory's business; results hold finished seeds
    order = {s: i for i, s in enumerate(r["seed"] for r in summary.get("runs", []))}
    runs = sorted(rows.values(), key=lambda r: (order.get(r["seed"], len(order)), r["seed"]))
    summary.update(
        runs=runs,
        mean_successes=_mean(r["successes"] for r in runs),
        mean_violations=_mean(r["violations"] for r in runs),
    )
    text = json.dumps(summary, indent=2) + "\n"
    if not ((dst / "summary.json").is_file() and (dst / "summary.json").read_text() == text):
        atomic.write_text(dst / "summary.json", text)
    written.append(dst / "summary.json")
    return len(runs)


def _mean(values) -> float:
    values = list(values)
    return round(sum(values) / len(values), 4) if values else 0.0


def provenance(study_dir: Path, code: dict[str, Any] | None = None) -> dict[str, Any]:
    """What ran: ``code`` (given by a running study) or the last invocation's code in ``study.json``, else
    the git state of the repository holding ``study_dir`` (a study run before its record kept it), else this
    code's; every commit the study's invocations recorded; the export's date, host and CPU."""
    record: dict[str, Any] = {}
    if (Path(study_dir) / "study.json").is_file():
        try:
            record = json.loads((Path(study_dir) / "study.json").read_text())
        except (OSError, ValueError):
            record = {}
    invocations = [i for i in record.get("invocations", []) if isinstance(i, dict)] if isinstance(record, dict) else []
    recorded = [i["code"] for i in invocations if isinstance(i.get("code"), dict)]
    source = "the running study"
    if code is None and recorded:
        code, source = recorded[-1], "study.json (the last run of the study command)"
    if code is None:
        code, source = code_version(Path(study_dir)), "the git checkout holding the study directory"
        if code["commit"] is None:
            code, source = code_version(), "the exporting code (the study recorded none)"
    commits = list(dict.fromkeys([*(c.get("describe") for c in recorded), code.get("describe")]))
    here = code_version()
    return {
        "commit": code.get("commit"),
        "describe": code.get("describe"),
        "source": source,
        "host": code.get("host"),
        "cpu": code.get("cpu"),
        "describes": [c for c in commits if c],
        "exported": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "exported_on": {"host": here["host"], "cpu": here["cpu"]},
    }


def export_study(study_dir: Path, to: Path, code: dict[str, Any] | None = None) -> dict[str, Any]:
    """Copy the small files of the study in ``study_dir`` into ``to`` (the module's layout) and write its
    ``provenance.json``; returns {"files", "bytes", "seeds"}. ConfigError where ``study_dir`` is no study
    directory, or ``to`` holds another study or config."""
    study_dir, to = Path(study_dir), Path(to)
    if not (study_dir / "study.yaml").is_file():
        raise ConfigError(
            f"{study_dir} is not a study directory (no study.yaml; `bresa study ... --out DIR` writes one)"
        )
    if study_dir.absolute() == to.absolute():
        raise ConfigError(f"--to {to} is the study directory itself")
    check_out_dir(to, "--to")
    import yaml

    from bresa_agent.experiments.study_config import record_trains
    from bresa_agent.training.run_records import read_record

    name = (read_record(study_dir / "study.yaml", yaml.safe_load) or {}).get("study")
    if (to / "study.yaml").is_file():
        theirs = (read_record(to / "study.yaml", yaml.safe_load) or {}).get("study")
        if theirs != name:
            raise ConfigError(f"{to} holds the results of study {theirs!r}, not {name!r}; choose another --to")
    record = read_record(study_dir / "study.yaml", yaml.safe_load)
    groups = [g for g in group_dirs(study_dir) if record_trains(record, g.parent.name, g.name)]
    for src in groups:  # every refusal before the first write
        check_same_run(src, to / src.relative_to(study_dir), "--to")
    written: list[Path] = []
    seeds = sum(_export_group(src, to / src.relative_to(study_dir), written) for src in groups)
    for name in STUDY_FILES:
        if (study_dir / name).is_file():
            _copy(study_dir / name, to / name, written)
    atomic.write_json(to / "provenance.json", provenance(study_dir, code))
    written.append(to / "provenance.json")
    return {"files": len(written), "bytes": sum(p.stat().st_size for p in written), "seeds": seeds}


def import_finished(src: Path, dst: Path, seeds: Sequence[int]) -> None:
    """Copy ``seeds`` of the exported (setting, method) ``src`` (a results folder) into the study's run
    directory ``dst``, and the tests' JSON that ``dst`` lacks: a resumed study then counts them as finished."""
    for seed in seeds:
        for name in SEED_FILES:
            if (src / f"seed_{seed}" / name).is_file():
                _copy(src / f"seed_{seed}" / name, dst / f"seed_{seed}" / name, [])
    for path in model_test_files(src):
        if path.suffix == ".json" and path.parent == src and not (dst / path.name).is_file():
            _copy(path, dst / path.name, [])


def git_toplevel(folder: Path) -> Path:
    """The work tree holding ``folder`` (or its nearest existing parent), or ConfigError."""
    above = next((p for p in [Path(folder).absolute(), *Path(folder).absolute().parents] if p.is_dir()), Path("/"))
    try:
        res = _git(above, "rev-parse", "--show-toplevel")
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ConfigError(f"--commit: git does not run ({exc})") from None
    if res.returncode != 0:
        raise ConfigError(f"--commit: {folder} is not in a git work tree ({res.stderr.strip().splitlines()[-1:]})")
    return Path(res.stdout.strip())


def commit_results(folder: Path, message: str, attempts: int = 5, also: Sequence[Path] = ()) -> str | None:
    """``git add FOLDER && git commit -m MESSAGE -- FOLDER`` in the work tree holding it (nothing else of that
    tree: the pathspec limits the commit; ``also``, files of the same tree committed with it); the new
    commit's hash, or None where they had no change. Another git command holding the index (``index.lock``)
    is waited for; RuntimeError with git's words when the commit fails otherwise."""
    top, folder = git_toplevel(folder), Path(folder).absolute()
    paths = [str(folder), *(str(Path(p).absolute()) for p in also)]
    for attempt in range(attempts):
        add = _git(top, "add", "--", *paths)
        if add.returncode == 0:
            if _git(top, "diff", "--cached", "--quiet", "--", *paths).returncode == 0:
                return None
            done = _git(top, "commit", "-q", "-m", message, "--", *paths)
            if done.returncode == 0:
                return _git(top, "rev-parse", "HEAD").stdout.strip()
            add = done
        if "index.lock" not in add.stderr or attempt == attempts - 1:
            why = (add.stderr.strip() or add.stdout.strip()).splitlines()
            raise RuntimeError(f"git commit of {folder} failed: {why[-1] if why else add.returncode}")
        time.sleep(1.0 + attempt)
    return None


def regenerate_readme(folder: Path) -> tuple[Path | None, str | None]:
    """The README beside the ``results/`` folder holding ``folder`` (``<top>/results/<study>``), its generated
    block rewritten from ``results/`` (``bresa report --readme``) so that a commit of new results keeps it
    true: (the README to commit with them, None) where it changed, (None, None) where there is no such
    README or nothing changed, (None, why) where it has changes of its own not yet committed (left alone:
    a commit of it would take them too)."""
    from bresa_agent.experiments.readme_block import README_BEGIN, README_FIGURE, update_readme, update_readme_figure

    top, folder = git_toplevel(folder), Path(folder).absolute()
    readme = top / "README.md"
    if folder.parent != top / "results" or not readme.is_file() or README_BEGIN not in readme.read_text():
        return None, None

    def update() -> bool:
        if folder.name == README_FIGURE.parent.name:  # the demo study's: its figure, committed with its folder
            update_readme_figure(folder.parent)
        return update_readme(readme, folder.parent)

    return _regenerate(top, readme, "its results block", "bresa report --readme README.md", update)


def regenerate_hypotheses(folder: Path) -> tuple[Path | None, str | None]:
    """``regenerate_readme`` for ``docs/maze_results.md``'s generated block (``bresa report --hypotheses``),
    where ``folder`` is one of the studies it reads (``report_control.HYPOTHESES_STUDIES``): without it a
    commit of their seeds leaves the doc's figures behind results/, and the test that guards them fails."""
    from bresa_agent.experiments.report_control import HYPOTHESES_BEGIN, HYPOTHESES_STUDIES, update_doc

    top, folder = git_toplevel(folder), Path(folder).absolute()
    doc = top / "docs" / "maze_results.md"
    if folder.parent != top / "results" or folder.name not in HYPOTHESES_STUDIES:
        return None, None
    if not doc.is_file() or HYPOTHESES_BEGIN not in doc.read_text():
        return None, None
    return _regenerate(
        top, doc, "its block", f"bresa report --hypotheses {doc}", lambda: update_doc(doc, folder.parent)
    )


def _regenerate(
    top: Path, doc: Path, block: str, command: str, update: Callable[[], bool]
) -> tuple[Path | None, str | None]:
    """``update()`` (rewrite ``doc``'s generated ``block``; whether it changed) unless ``doc`` has uncommitted
    changes of its own: (``doc``, None) where it changed, (None, None) where not, (None, why) where left alone."""
    if _git(top, "diff", "--quiet", "HEAD", "--", str(doc)).returncode != 0:
        return None, f"{doc} has uncommitted changes: {block} is left to `{command}`"
    return (doc if update() else None), None


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa results", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    export = sub.add_parser("export", help="copy a study directory's small files into a results folder")
    export.add_argument("study_dir", type=Path, help="a `bresa study` output directory (runs/X)")
    export.add_argument("--to", type=Path, required=True, help="the results folder (results/<study>)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        done = export_study(args.study_dir, args.to)
    except (ConfigError, OSError) as exc:
        print(f"bresa results: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"results of {args.study_dir}: {done['seeds']} finished seeds, {done['files']} files, "
        f"{done['bytes'] / 1e3:.0f} kB -> {args.to}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
