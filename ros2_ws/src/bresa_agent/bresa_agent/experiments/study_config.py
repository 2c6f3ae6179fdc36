"""Study files: the experiments of the paper's evaluation (Sec. IV), one YAML each.

A study is a task, episodes, seeds and methods, a base list of ``--set`` overrides and a list of named
settings with their own overrides (a parameter sweep is one setting per value). Every (setting, method,
seed) is an independent training job; ``model_test`` adds the model test of Table I (the best seed of a
(setting, method), run without learning). The shipped studies are in ``config/studies/``::

    study: nav_sigma
    task: nav
    episodes: 120
    seeds: 20                       # a count (0..19) or a list of seeds
    methods: [bresa, baseline]
    set: [agent.eps_safe=0.30]      # base overrides of every job
    settings:                       # named settings, each with its own overrides ...
      - {name: default, set: []}
      - {name: tight, set: [agent.gamma_safe=0.5], methods: [bresa]}   # ... and, optionally, its methods
    control: default                # optional: the setting the others are read against (``bresa report``)
    sweep: {key: env.sigma, values: [0.02, 0.04, 0.08]}   # ... and/or one setting per value
    model_test: {episodes: 200, methods: [bresa], test_seed: 10000}
    perturbation_test: {forces: [5, 10, 20], episodes: 200}   # the model test again, the peg pushed (maze)

``perturbation_test`` is the paper's stick test of Table I's real-world rows, in simulation: the model test of
the same best seeds run again with random pushes on the peg (``env.push_force`` N at each level, at the env's
``push_rate`` and ``push_duration``), one ``evaluate_push_force<F>.json`` per level and their
``perturbation.json`` (successes, violations, reflexes per level) beside ``evaluate.json``.

A setting's ``methods`` (a subset of the study's) are the methods it trains: a change that only the reflex
sees needs no baseline run. ``control`` names the setting each other one changes one thing of: the report
gives every setting's figures beside the control's (``report_control``).
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from bresa_agent.config import (
    METHODS,
    TASK_ENV_CONFIGS,
    ConfigError,
    RunConfig,
    check_files,
    check_seeds,
    load_run_config,
    with_env_overrides,
)
from bresa_agent.overrides import override_key, override_value
from bresa_agent.yaml_values import as_number, as_numbers

KEYS = {
    "study",
    "description",
    "task",
    "episodes",
    "seeds",
    "methods",
    "set",
    "settings",
    "sweep",
    "model_test",
    "perturbation_test",
    "control",
}
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
RESERVED = {"offline", "figures", "report.md", "study.yaml", "study.json"}
"""Names in a study directory that are not settings: the offline data's cache, the report and its figures,
the study's own files."""


@dataclass(frozen=True)
class Setting:
    """One point of a study: a name (its output folder) and the overrides on top of the base ones."""

    name: str
    overrides: tuple[str, ...] = ()
    value: Any = None
    """The swept value, for a setting made by ``sweep`` (None otherwise)."""
    methods: tuple[str, ...] | None = None
    """The methods this setting trains, a subset of the study's (None: every method of the study)."""


@dataclass(frozen=True)
class ModelTest:
    """The model test of Table I: the best seed of each listed method, ``episodes`` runs without learning."""

    episodes: int = 200
    methods: tuple[str, ...] = ("bresa",)
    test_seed: int = 10_000


@dataclass(frozen=True)
class PerturbationTest:
    """The perturbation test: the model test of each ``model_test`` method's best seed again, ``episodes`` runs
    with random pushes of ``force`` N on the peg, per force (the paper's stick test, in simulation)."""

    forces: tuple[float, ...]
    episodes: int = 200

    @staticmethod
    def overrides(force: float) -> tuple[str, ...]:
        """The ``bresa evaluate --set`` assignments of the level ``force``."""
        return (f"env.push_force={json.dumps(force)}",)


@dataclass(frozen=True)
class Study:
    name: str
    task: str
    episodes: int
    seeds: tuple[int, ...]
    methods: tuple[str, ...]
    base: tuple[str, ...] = ()
    settings: tuple[Setting, ...] = (Setting("default"),)
    sweep_key: str | None = None
    model_test: ModelTest | None = None
    perturbation_test: PerturbationTest | None = None
    description: str = ""
    control: str | None = None
    """The setting the others are read against (``control:``), or None."""
    extra: tuple[str, ...] = ()
    """``bresa study --set`` overrides: after the study's and each setting's own."""
    runs: dict[tuple[str, str], RunConfig] = field(default_factory=dict, compare=False, repr=False)
    """The validated RunConfig of every (setting, method), filled by ``load_study``."""

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "study": self.name,
            "description": self.description,
            "task": self.task,
            "episodes": self.episodes,
            "seeds": list(self.seeds),
            "methods": list(self.methods),
            "set": list(self.base),
            **({"extra_set": list(self.extra)} if self.extra else {}),
            "settings": [
                {
                    "name": s.name,
                    "set": list(s.overrides),
                    "value": s.value,
                    **({"methods": list(s.methods)} if s.methods is not None else {}),
                }
                for s in self.settings
            ],
        }
        if self.control:
            out["control"] = self.control
        if self.sweep_key:
            out["sweep_key"] = self.sweep_key
        if self.model_test:
            out["model_test"] = {
                "episodes": self.model_test.episodes,
                "methods": list(self.model_test.methods),
                "test_seed": self.model_test.test_seed,
            }
        if self.perturbation_test:
            out["perturbation_test"] = {
                "forces": list(self.perturbation_test.forces),
                "episodes": self.perturbation_test.episodes,
            }
        return out

    def methods_of(self, setting: Setting) -> tuple[str, ...]:
        """The methods ``setting`` trains, in the study's order."""
        return tuple(m for m in self.methods if setting.methods is None or m in setting.methods)

    def overrides(self, setting: Setting) -> list[str]:
        """The ``--set`` overrides of ``setting``'s jobs, in the order they apply."""
        return [*self.base, *setting.overrides, *self.extra]


def record_trains(record: Any, setting: str, method: str) -> bool:
    """Whether a study's record (its ``study.yaml`` as a study directory or results folder holds it:
    ``Study.to_dict``) has ``setting`` train ``method``: of a setting's own ``methods`` (``Study.methods_of``),
    any method where the setting names none or the record does not name the setting. The export and the
    report leave out a folder it does not train (an empty one of a study run before the setting said so)."""
    settings = record.get("settings") if isinstance(record, dict) else None
    entry = next(
        (s for s in settings or [] if isinstance(s, dict) and str(s.get("name")) == str(setting)),
        None,
    )
    own = entry.get("methods") if entry is not None else None
    return own is None or method in ([own] if isinstance(own, str) else own)


def studies_dir() -> Path:
    """The installed (or source) ``config/studies`` folder of bresa_agent."""
    from bresa_msgs_py.share import share_dir

    return share_dir("bresa_agent") / "config" / "studies"


def find_study(name_or_path: str | Path) -> Path:
    """A study file by path, or by name among the shipped studies (``nav_main`` -> ``nav_main.yaml``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    if path.suffix in ("", ".yaml") and len(path.parts) == 1:
        try:
            shipped = studies_dir() / f"{path.stem}.yaml"
        except FileNotFoundError:
            shipped = None
        if shipped is not None and shipped.is_file():
            return shipped
    known = sorted(p.stem for p in studies_dir().glob("*.yaml")) if studies_dir().is_dir() else []
    raise ConfigError(f"no study {str(name_or_path)!r}: not a file, nor one of: {', '.join(known)}")


def _int(name: str, value: Any, low: int = 1) -> int:
    value = as_number(value, integer=True)  # 1e2 (a string to PyYAML)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


def _overrides(name: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, str) and "=" in v for v in value):
        raise ConfigError(f"{name} must be a list of 'key=value' strings, got {value!r}")
    return tuple(value)


def _methods(name: str, value: Any) -> tuple[str, ...]:
    methods = [value] if isinstance(value, str) else value
    if not isinstance(methods, list) or not methods:
        raise ConfigError(f"{name} must list methods ({', '.join(METHODS)}), got {value!r}")
    for m in methods:
        if m not in METHODS:
            raise ConfigError(f"{name}: unknown method {m!r} (known: {', '.join(METHODS)})")
    if len(set(methods)) != len(methods):
        raise ConfigError(f"{name} has duplicates: {methods}")
    return tuple(methods)


def _sweep(data: Any) -> tuple[str, list[Setting]]:
    if not isinstance(data, dict) or set(data) - {"key", "values", "name"} or "key" not in data or "values" not in data:
        raise ConfigError(f"sweep must be {{key: section.param, values: [...], name: optional prefix}}, got {data!r}")
    key, values = data["key"], data["values"]
    if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][\w.]*", key):
        raise ConfigError(f"sweep.key must be a dotted parameter name, got {key!r}")
    if not isinstance(values, list) or not values:
        raise ConfigError(f"sweep.values must be a non-empty list, got {values!r}")
    values = as_numbers(values)  # 1e-2 (a string to PyYAML) is the number 0.01, named sigma_0.01
    prefix = data.get("name", key.rsplit(".", 1)[-1])
    settings = [
        Setting(
            f"{prefix}_{json.dumps(v) if not isinstance(v, str) else v}".replace(" ", ""),
            (f"{key}={json.dumps(v)}",),
            v,
        )
        for v in values
    ]
    return key, settings


def parse_study(data: Any, source: str = "study") -> Study:
    """A Study from its YAML mapping (not yet validated against the task's config: see ``load_study``)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping")
    unknown = sorted(set(data) - KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown study key {unknown[0]!r} (known: {', '.join(sorted(KEYS))})")
    for key in ("task", "episodes", "seeds", "methods"):
        if key not in data:
            raise ConfigError(f"{source}: missing {key!r}")
    task = data["task"]
    if task not in TASK_ENV_CONFIGS:
        raise ConfigError(f"{source}: unknown task {task!r} (known: {', '.join(TASK_ENV_CONFIGS)})")
    seeds = data["seeds"]
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = list(range(_int("seeds", seeds)))
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"{source}: seeds must be a count or a non-empty list, got {seeds!r}")
    seeds = [_int("seeds[]", s, 0) for s in seeds]
    check_seeds(seeds, f"{source}: seeds")
    methods = _methods("methods", data["methods"])
    settings, sweep_key = _settings(data, source, methods)
    model_test = _model_test(data.get("model_test"), source)
    control = data.get("control")
    if control is not None and str(control) not in [s.name for s in settings]:
        raise ConfigError(f"{source}: control {control!r} is none of the study's settings")
    if model_test and set(model_test.methods) - set(methods):
        raise ConfigError(f"{source}: model_test.methods must be among the study's methods {list(methods)}")
    perturbation = _perturbation(data.get("perturbation_test"), model_test, source)
    return Study(
        name=str(data.get("study") or Path(source).stem),
        task=task,
        episodes=_int("episodes", data["episodes"]),
        seeds=tuple(seeds),
        methods=methods,
        base=_overrides("set", data.get("set")),
        settings=tuple(settings),
        sweep_key=sweep_key,
        model_test=model_test,
        perturbation_test=perturbation,
        description=str(data.get("description") or ""),
        control=None if control is None else str(control),
    )


def _settings(data: dict[str, Any], source: str, methods: tuple[str, ...]) -> tuple[list[Setting], str | None]:
    """The study's named settings and those of its sweep, checked as folder names (and each one's methods:
    of the study's ``methods``); and the swept key."""
    settings: list[Setting] = []
    if "settings" in data and not (isinstance(data["settings"], list) and data["settings"]):
        raise ConfigError(
            f"{source}: settings must be a non-empty list (or left out: one setting, 'default'), "
            f"got {data['settings']!r}"
        )
    for i, entry in enumerate(data.get("settings") or []):
        if not isinstance(entry, dict) or set(entry) - {"name", "set", "methods"} or "name" not in entry:
            raise ConfigError(
                f"{source}: settings[{i}] must be {{name: ..., set: [...], methods: optional}}, got {entry!r}"
            )
        if not isinstance(entry["name"], (str, int, float)) or isinstance(entry["name"], bool):
            raise ConfigError(f"{source}: settings[{i}].name must be a folder name, got {entry['name']!r}")
        own = None
        if entry.get("methods") is not None:
            own = _methods(f"settings[{i}].methods", entry["methods"])
            if set(own) - set(methods):
                raise ConfigError(f"{source}: settings[{i}].methods {list(own)} must be of the study's {list(methods)}")
        settings.append(Setting(str(entry["name"]), _overrides(f"settings[{i}].set", entry.get("set")), methods=own))
    sweep_key = None
    if data.get("sweep") is not None:
        sweep_key, swept = _sweep(data["sweep"])
        settings += swept
    settings = settings or [Setting("default")]
    names = [s.name for s in settings]
    for n in names:
        if not NAME.match(n):
            raise ConfigError(f"{source}: setting name {n!r} is not a plain folder name")
        if n in RESERVED:
            raise ConfigError(f"{source}: setting name {n!r} is the study directory's own; choose another")
    if len(set(names)) != len(names):
        raise ConfigError(f"{source}: setting names repeat: {names}")
    return settings, sweep_key


def _model_test(mt: Any, source: str) -> ModelTest | None:
    """``model_test: {episodes, methods, test_seed}``, or None."""
    if mt is None:
        return None
    if not isinstance(mt, dict) or set(mt) - {"episodes", "methods", "test_seed"}:
        raise ConfigError(f"{source}: model_test must be {{episodes, methods, test_seed}}, got {mt!r}")
    return ModelTest(
        _int("model_test.episodes", mt.get("episodes", 200)),
        _methods("model_test.methods", mt.get("methods", ["bresa"])),
        _int("model_test.test_seed", mt.get("test_seed", 10_000), 0),
    )


def _perturbation(data: Any, model_test: ModelTest | None, source: str) -> PerturbationTest | None:
    """``perturbation_test: {forces: [...], episodes: N}`` (episodes: the model test's), or None."""
    if data is None:
        return None
    if not isinstance(data, dict) or set(data) - {"forces", "episodes"} or "forces" not in data:
        raise ConfigError(f"{source}: perturbation_test must be {{forces: [N, ...], episodes: optional}}, got {data!r}")
    if model_test is None:
        raise ConfigError(f"{source}: perturbation_test repeats the model test with pushes: it needs model_test")
    forces = as_numbers(data["forces"]) if isinstance(data["forces"], list) else data["forces"]
    if (
        not isinstance(forces, list)
        or not forces
        or len(set(forces)) != len(forces)
        or not all(isinstance(f, (int, float)) and not isinstance(f, bool) and f > 0 for f in forces)
    ):
        raise ConfigError(f"{source}: perturbation_test.forces must be distinct forces > 0 (N), got {data['forces']!r}")
    return PerturbationTest(
        tuple(forces), _int("perturbation_test.episodes", data.get("episodes", model_test.episodes))
    )


def load_study(name_or_path: str | Path, extra: tuple[str, ...] = ()) -> Study:
    """Read, parse and validate a study: every (setting, method) RunConfig is built by ``load_run_config``,
    so an unknown parameter or an invalid swept value fails here, before any job starts. ``extra``
    overrides (``bresa study --set``) go after the study's and each setting's own; ``episodes=N`` among
    them replaces the study's episodes. Two settings that train the same config are an error."""
    path = find_study(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from exc
    study = parse_study(data, str(path))
    for where, overrides in [("set", study.base), *((f"setting {s.name!r}", s.overrides) for s in study.settings)]:
        if any(override_key(o) == "episodes" for o in overrides):
            raise ConfigError(
                f"{path}: {where} sets episodes, which is the study's own field (episodes: "
                f"{study.episodes}); one study trains one length"
            )
    episodes = [o for o in extra if override_key(o) == "episodes"]
    extra = tuple(o for o in extra if override_key(o) != "episodes")
    if study.sweep_key and any(override_key(o) == study.sweep_key for o in extra):
        raise ConfigError(
            f"--set {study.sweep_key}: the study sweeps {study.sweep_key}, and this would give its settings one value"
        )
    study = dataclasses.replace(
        study,
        extra=extra,
        runs={},
        episodes=_int("--set episodes", override_value(episodes[-1])) if episodes else study.episodes,
    )
    seen: dict[tuple[str, str], str] = {}
    for setting in study.settings:
        for method in study.methods_of(setting):
            try:
                run = load_run_config(study.task, method, overrides=study.overrides(setting), episodes=study.episodes)
                check_files(run)  # (on Ray too: the layout must be where the study starts)
            except (ConfigError, FileNotFoundError) as exc:
                raise ConfigError(f"{path}: setting {setting.name!r}, method {method!r}: {exc}") from exc
            same = (method, json.dumps(run.to_dict(), sort_keys=True))
            if same in seen:
                raise ConfigError(
                    f"{path}: settings {seen[same]!r} and {setting.name!r} train the same config"
                    f"{' (after --set)' if extra else ''}; one would repeat the other's jobs"
                )
            seen[same] = setting.name
            study.runs[(setting.name, method)] = run
    _check_perturbation(study, path)
    return study


def _check_perturbation(study: Study, path: Path) -> None:
    """ConfigError where a level of the perturbation test is no env of the tested runs (the nav task has no
    pushes)."""
    pt = study.perturbation_test
    for (setting, method), run in study.runs.items() if pt else ():
        if method in study.model_test.methods:
            for force in pt.forces:
                try:
                    with_env_overrides(run, pt.overrides(force))
                except ConfigError as exc:
                    raise ConfigError(f"{path}: perturbation_test, setting {setting!r}: {exc}") from None
