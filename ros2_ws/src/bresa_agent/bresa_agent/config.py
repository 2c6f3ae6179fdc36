"""Typed, validated configuration of a training run, read from plain YAML.

A run is (task, method, episodes) plus one frozen dataclass per component. The defaults and the
paper's per-method values live in ``config/<task>.yaml``; a user file (``--config``, the same shape) and
``--set key=value`` override them. These files are no node's parameters, so they are not in the
``/node: ros__parameters:`` shape of a ROS params file (``docs/node_graph.md``, "Parameters"): the nodes'
settings that must match a run are checked against the nodes' own parameters (``node_specs.env_differences``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml

from bresa_agent.config_error import ConfigError
from bresa_agent.overrides import set_dotted
from bresa_agent.yaml_values import as_number
from bresa_msgs_py.checks import require_positive
from bresa_msgs_py.share import config_file
from bresa_sim.maze import MazeConfig
from bresa_sim.nav import NavConfig

METHODS = ("bresa", "baseline")
RISK_TARGETS = ("task", "recovery", "shielded")
RISK_LOSSES = ("mse", "bce")
SEGMENT_TARGETS = ("policy", "continuation")
TASK_ACTIONS = ("executed", "intended")
UPDATES = ("autograd", "explicit")
UPDATE_KEYS = ("sac_update", "safety_update")
"""The agent's keys that choose how an update is computed (``UPDATES``), not what it learns."""


def check_update(update: str) -> None:
    """ValueError unless ``update`` names one of ``UPDATES`` (the learners' own check of their argument)."""
    if update not in UPDATES:
        raise ValueError(f"update must be one of {', '.join(UPDATES)}, got {update!r}")


@dataclass(frozen=True)
class AgentConfig:
    """The learners (Sec. III-B, IV-B); per-method discounts come from the task YAML."""

    gamma_task: float = 0.95
    """Task discount gamma_task (Sec. IV-B.1, Bresa)."""
    gamma_safe: float = 0.65
    """Safety-critic discount gamma_safe (Sec. IV-B.1, Bresa)."""
    eps_safe: float = 0.30
    """Safety threshold eps_safe (Sec. IV-B.1)."""
    lr: float = 3e-4
    """Adam learning rate of the task policy's actor and critics (SAC / Recovery RL)."""
    safety_lr: float = 1e-3
    """Adam learning rate of Q_risk and pi_rec. Measured on nav: at 3e-4, 5000 pretraining steps leave
    Q_risk blind to the walls (risk 0.3 for a 3-unit step into one); 1e-3 resolves them."""
    batch_size: int = 256
    """Minibatch size of every update."""
    buffer_size: int = 1_000_000
    """Replay capacity, per buffer."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layers of every MLP (Q_risk: twin 256-256)."""
    tau: float = 0.005
    """Polyak rate of the target networks (the task critic's, and Q_risk's unless ``tau_safe``)."""
    tau_safe: float | None = None
    """Polyak rate of Q_risk's target network; None: ``tau``, SAC's (not stated in the paper; Recovery RL's
    code averages Q_risk's target at 2e-4, far slower than its SAC's 5e-3)."""
    alpha: float = 0.2
    """SAC temperature; the initial value when ``auto_alpha`` (Sec. IV-B: auto for nav, 0.2 fixed for the maze)."""
    auto_alpha: bool = True
    """Tune alpha toward the target entropy -dim(A) (Sec. IV-B.1)."""
    recovery_noise: float = 0.1
    """Std of the Gaussian exploration noise of the DDPG recovery policy, in normalized action units."""
    violation_share: float = 0.1
    """Least share of violations in each safety-critic batch (Recovery RL's balanced sampling)."""
    pretrain_steps: int = 10000
    """Offline gradient steps of Q_risk and pi_rec before online training (Sec. III-B)."""
    learning_starts: int = 256
    """Decisions before the first online update."""
    reward_scale: float = 0.01
    """Factor on the reward in the task critic's target (not in the paper; keeps Q-values O(1))."""
    terminal_on_violation: bool = False
    """Treat a violation as terminal in the task critic's target. False bootstraps through it: the
    episode is reset there, but the task is not rewarded for ending it (not stated in the paper)."""
    risk_target: str = "task"
    """The next action in Q_risk's TD target. ``task``: pi_task(s'), as in Recovery RL's code and the paper.
    ``recovery``: pi_rec(s'), the DDPG recovery policy's deterministic action (the paper, Sec. IV-B.2: "DDPG
    is used for recovery policy and safety critic model", read as Q_risk being the DDPG critic of pi_rec).
    ``shielded`` (ours, not in the paper): pi_task(s'), or pi_rec(s') where the target critic rates
    pi_task(s') above eps_safe, so that Q_risk is the risk of the policy that actually runs. With
    ``task``, a state whose pi_task(s) is rated r makes every small action there score about
    gamma_safe * r, and Bresa's reflex then stops the recovery action's first minor action too
    (measured on the maze: the peg holds for the whole horizon)."""
    risk_loss: str = "mse"
    """Q_risk's loss: ``mse``, the squared error to the TD target (Recovery RL); ``bce`` (ours), the
    cross-entropy of its logits against the target, a probability too. With mse, a sigmoid driven far into
    saturation stops learning: measured on the maze with the shielded target, online violations rated
    about 1e-10 (ROC AUC about 0.3 on the online tuples)."""
    segment_every: int = 0
    """Also store each action's execution in segments of this many minor actions as Q_risk tuples
    (s_hat, a_hat, s_hat', c): the state and minor action at a segment's first tick, the state after it
    and the constraint; in the safety buffer only (ours, not in the paper; 0: off, the paper's
    decision-level tuples only). The reflex asks Q_risk(s_hat, a_hat) at mid-action states (moving, in
    contact) that decision-level tuples, which start at an action's start, do not cover."""
    task_action: str = "executed"
    """The action stored with a decision in the task policy's buffer. ``executed``: a' = p_{k+1} - p_k, the
    paper's (Sec. III-C), for every decision. ``intended`` (ours, not in the paper): the action pi_task or
    pi_rec chose, where no reflex cut it, and a' only where one did. Q_risk's buffer keeps a' either way.
    With ``executed``, an action a wall stops short is stored as the shorter one, so SAC's critic never sees
    the push it chose and bootstraps at it from the shorter ones: measured on the maze, where the seeds that
    never reach the goal push into the start's corner with Q-values far above any return
    (docs/maze_results.md, "Why some seeds lock")."""
    sac_update: str = "autograd"
    """How SAC's update gets its gradients: ``autograd`` (torch, the default), or ``explicit``, an opt-in
    accelerator with the gradients written out in two compiled calls (``sac_explicit``): the same update to
    float rounding, for two hidden layers and plain Adam; another shape falls back to autograd with one
    log line (``docs/training_speed.md``)."""
    safety_update: str = "autograd"
    """How Q_risk's and pi_rec's updates get their gradients: ``autograd`` (the default), or ``explicit``,
    written out in one compiled call each (``safety_explicit``), under the same conditions and fallback."""
    segment_target: str = "policy"
    """The next action in a segment's TD target. ``policy``: as for every tuple (``risk_target``).
    ``continuation`` (ours, not in the paper): the next minor action of the same trajectory where the
    action went on after the segment (executed, or stopped there by the reflex), unshielded: Q_risk(s_hat,
    a_hat) is then the risk of carrying on with the action, which is what the reflex asks. With ``policy``,
    a segment that ends inside the action bootstraps from a new decision at its end (under ``shielded``
    mostly pi_rec, which backs off), so only the segment that itself violates is rated risky."""

    @property
    def safety_tau(self) -> float:
        """Q_risk's Polyak rate: ``tau_safe``, or ``tau`` where it is unset."""
        return self.tau if self.tau_safe is None else self.tau_safe

    def __post_init__(self) -> None:
        for name in ("gamma_task", "gamma_safe"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise ConfigError(f"agent.{name} must be in (0, 1), got {v}")
        _check_range("agent.eps_safe", self.eps_safe, 0.0, 1.0)
        _check_range("agent.violation_share", self.violation_share, 0.0, 1.0)
        _check_range("agent.tau", self.tau, 0.0, 1.0)
        if self.tau_safe is not None:
            _check_range("agent.tau_safe", self.tau_safe, 0.0, 1.0)
        _check_choice("agent.risk_target", self.risk_target, RISK_TARGETS)
        _check_choice("agent.task_action", self.task_action, TASK_ACTIONS)
        require_positive("agent.", self, "lr", "safety_lr", "alpha", "reward_scale", error=ConfigError)
        for name in ("batch_size", "buffer_size"):
            if getattr(self, name) < 1:
                raise ConfigError(f"agent.{name} must be >= 1, got {getattr(self, name)}")
        if self.recovery_noise < 0 or self.pretrain_steps < 0 or self.learning_starts < 0:
            raise ConfigError("agent.recovery_noise, pretrain_steps and learning_starts must be >= 0")
        _check_choice("agent.risk_loss", self.risk_loss, RISK_LOSSES)
        if self.segment_every < 0:
            raise ConfigError(f"agent.segment_every must be >= 0, got {self.segment_every}")
        _check_choice("agent.segment_target", self.segment_target, SEGMENT_TARGETS)
        if self.segment_target == "continuation" and self.segment_every == 0:
            raise ConfigError("agent.segment_target=continuation needs agent.segment_every > 0 (segments to store)")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ConfigError(f"agent.hidden must list positive layer sizes, got {self.hidden}")
        for name in UPDATE_KEYS:
            _check_choice(f"agent.{name}", getattr(self, name), UPDATES)


@dataclass(frozen=True)
class OfflineConfig:
    """Offline data for pretraining Q_risk and pi_rec (Sec. IV-B.1a, IV-B.2a)."""

    n_tuples: int = 100_000
    """Tuples [s, a, s', c] collected (nav: 100k; maze: 50k)."""
    max_consecutive: int = 10
    """Actions per random start point, stopping at a violation."""
    minorization: float = 0.25
    """Nav: share of the (uniformly sized) actions scaled to the minor action size (Sec. IV-B.1a)."""
    exp_lambda: float = 1.0
    """Maze: ||dp|| ~ Exp(lambda) * a_max, values over a_max discarded (Sec. IV-B.2a: lambda = 1)."""
    min_violation_share: float = 0.05
    """Safe tuples are discarded until at least this share are violations."""
    seed: int | None = None
    """Seed of the data collection; None uses each training seed's own data. With a seed, every training
    seed shares one dataset, collected once and cached in the run directory (as the paper collected one)."""

    def __post_init__(self) -> None:
        for name in ("n_tuples", "max_consecutive"):
            if getattr(self, name) < 1:
                raise ConfigError(f"offline.{name} must be >= 1, got {getattr(self, name)}")
        if self.seed is not None and self.seed < 0:
            raise ConfigError(f"offline.seed must be >= 0 (or null: each training seed's own), got {self.seed}")
        require_positive("offline.", self, "exp_lambda", error=ConfigError)
        _check_range("offline.minorization", self.minorization, 0.0, 1.0)
        _check_range("offline.min_violation_share", self.min_violation_share, 0.0, 1.0)


TASK_ENV_CONFIGS: dict[str, type] = {"nav": NavConfig, "maze": MazeConfig}


@dataclass(frozen=True)
class RunConfig:
    """Everything one seed of one training run needs."""

    task: str
    method: str
    episodes: int = 120
    """Training episodes per seed (Sec. IV-B.1b: 120)."""
    checkpoint_every: int = 10
    """Episodes between checkpoints (the last episode always checkpoints)."""
    env: Any = None
    agent: AgentConfig = field(default_factory=AgentConfig)
    offline: OfflineConfig = field(default_factory=OfflineConfig)

    def __post_init__(self) -> None:
        if self.task not in TASK_ENV_CONFIGS:
            raise ConfigError(f"unknown task {self.task!r} (known: {', '.join(TASK_ENV_CONFIGS)})")
        if self.method not in METHODS:
            raise ConfigError(f"unknown method {self.method!r} (known: {', '.join(METHODS)})")
        for name in ("episodes", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.env is None:
            object.__setattr__(self, "env", TASK_ENV_CONFIGS[self.task]())

    @property
    def reflex(self) -> bool:
        """Bresa checks every minor action; the baseline checks once per decision (Eq. 1)."""
        return self.method == "bresa"

    @property
    def physics_version(self) -> int | None:
        """The maze scene's ``SCENE_VERSION``, which keys its offline cache and a run directory's
        ``layout.json``; None on nav, whose dynamics are the paper's equations."""
        return getattr(self.env, "physics_version", None)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _check_choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")


def _check_range(name: str, value: float, low: float, high: float) -> None:
    if not low <= value <= high:
        raise ConfigError(f"{name} must be in [{low}, {high}], got {value}")


def config_mapping(data: Any, source: str) -> dict[str, Any]:
    """The settings of a training config file (plain YAML: ``task:``, ``env:``, ``agent:``, ``bresa:`` ...);
    ConfigError for anything else, and a ROS params file (``/bresa_agent: ros__parameters:``) in particular."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of settings (task:, env:, agent:, ...), got {data!r}")
    if (
        len(data) == 1
        and isinstance(next(iter(data.values())), dict)
        and "ros__parameters" in next(iter(data.values()))
    ):
        raise ConfigError(
            f"{source}: a training config is plain YAML (task:, env:, agent:, ...), not a ROS params file: "
            f"drop the '{next(iter(data))}:' and 'ros__parameters:' lines and unindent the rest"
        )
    for method in METHODS:
        if data.get(method) is not None and not isinstance(data[method], dict):
            raise ConfigError(f"{source}: the {method} section must be a mapping, got {data[method]!r}")
    return dict(data)


def _merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def check_files(run: RunConfig) -> None:
    """The files the run's env reads (its layout) load. The commands that start jobs ask before the first;
    building a config does not (a trained run's config.yaml still loads after its layout file moved)."""
    try:
        run.env.load_layout()
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise ConfigError(f"env.layout {run.env.layout!r}: {str(exc).splitlines()[0]}") from None


MAX_SEED = 2**32 - 1
"""The largest seed (torch.manual_seed takes none of 2^64 and above; a job derives its generators' seeds)."""


def check_seeds(seeds: Sequence[int], flag: str = "--seeds") -> None:
    """Seeds are integers in [0, MAX_SEED] (numpy's and gymnasium's generators take no negative ones), each once."""
    if any(not 0 <= s <= MAX_SEED for s in seeds):
        raise ConfigError(f"{flag} must be in [0, 2^32 - 1], got {[s for s in seeds if not 0 <= s <= MAX_SEED]}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"{flag} has duplicates: {list(seeds)}")


def _coerce(name: str, kind: Any, value: Any) -> Any:
    if kind in (int, float):  # 1e-3, which PyYAML reads as a string
        value = as_number(value, integer=kind is int)
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):  # Optional[X]: None or an X
        (inner,) = [a for a in typing.get_args(kind) if a is not type(None)]
        return None if value is None else _coerce(name, inner, value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{name} must be a list, got {value!r}")
        (item, _) = typing.get_args(kind)
        return tuple(_coerce(name, item, v) for v in value)
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return value
    if kind is int:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or (isinstance(value, float) and not (math.isfinite(value) and value.is_integer()))
        ):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
        return int(value)
    if kind is float:  # (no setting here means anything by an infinite or NaN value)
        try:
            number = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
        except OverflowError:
            number = None
        if number is None or not math.isfinite(number):
            raise ConfigError(f"{name} must be a finite number, got {value!r}")
        return number
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a string, got {value!r}")
        return value
    return value


def _known_keys(cls: type, data: dict[str, Any], prefix: str = "", env_cls: type | None = None) -> None:
    """Every key of ``data`` names a field of ``cls`` (``env_cls``: the type of the field ``env``, recursively:
    a section's sub-sections too); ConfigError naming the first that does not."""
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'} must be a mapping, got {data!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown config key {prefix + unknown[0]!r} (known: {', '.join(sorted(names))})")
    if env_cls is not None:
        hints = typing.get_type_hints(cls)
        for key, value in data.items():
            kind = env_cls if key == "env" else hints[key]
            if dataclasses.is_dataclass(kind) and isinstance(value, dict):
                _known_keys(kind, value, f"{prefix}{key}.", env_cls)


def build(cls: type, data: dict[str, Any], prefix: str = "") -> Any:
    """A frozen dataclass from a mapping; unknown keys and ill-typed values raise ConfigError."""
    hints = typing.get_type_hints(cls)
    _known_keys(cls, data, prefix)
    kwargs = {}
    for key, value in data.items():
        kind = hints[key]
        if dataclasses.is_dataclass(kind):
            kwargs[key] = build(kind, value, f"{prefix}{key}.")
        else:
            kwargs[key] = _coerce(prefix + key, kind, value)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:  # a component's own validation (e.g. NavConfig)
        raise ConfigError(f"{prefix.rstrip('.') or cls.__name__}: {exc}") from exc


def default_file(task: str) -> Path:
    if task not in TASK_ENV_CONFIGS:
        raise ConfigError(f"unknown task {task!r} (known: {', '.join(TASK_ENV_CONFIGS)})")
    return config_file("bresa_agent", f"{task}.yaml")


def load_run_config(
    task: str,
    method: str,
    config: str | Path | None = None,
    overrides: typing.Sequence[str] = (),
    episodes: int | None = None,
) -> RunConfig:
    """Task defaults, then the method's section, then ``config``, then ``--set`` overrides. The keys of the
    other method's section of ``config`` are checked too (a misspelt one is an error now, not when that
    method is trained with the same file)."""
    if method not in METHODS:
        raise ConfigError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    path = default_file(task)
    data = config_mapping(yaml.safe_load(path.read_text()), str(path))
    sections = {m: data.pop(m, {}) or {} for m in METHODS}
    data = _merge(data, sections[method])
    if config is not None:
        user_path = Path(config)
        if not user_path.is_file():
            raise ConfigError(f"config file {user_path} does not exist")
        try:
            user = config_mapping(yaml.safe_load(user_path.read_text()), str(user_path))
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{user_path}: not valid YAML ({str(exc).splitlines()[0]})") from None
        user_sections = {m: user.pop(m, {}) or {} for m in METHODS}
        for other, section in user_sections.items():
            if other != method:
                _known_keys(RunConfig, section, f"{other}.", TASK_ENV_CONFIGS[task])
        data = _merge(_merge(data, user), user_sections[method])
    for assignment in overrides:
        set_dotted(data, assignment)
    if episodes is not None:
        data["episodes"] = episodes
    data_task = data.setdefault("task", task)
    if data_task != task:
        raise ConfigError(f"config is for task {data_task!r}, not {task!r}")
    if data.get("method", method) != method:
        raise ConfigError(
            f"method {data['method']!r} in the config or --set: the method is chosen by --method "
            f"({method!r} here), or by a method's section of the file"
        )
    data["method"] = method
    env_cls = TASK_ENV_CONFIGS[task]
    env = build(env_cls, data.pop("env", {}) or {}, "env.")
    return dataclasses.replace(build(RunConfig, data, ""), env=env)


def with_env_overrides(run: RunConfig, overrides: typing.Sequence[str]) -> RunConfig:
    """``run`` with ``env.KEY=VALUE`` assignments applied and validated as ``--set`` ones are. Only the env:
    a trained run's networks and learning settings are what its checkpoints hold."""
    data = run.to_dict()
    for assignment in overrides:
        if not assignment.strip().startswith("env."):
            raise ConfigError(f"--set {assignment}: a test of a trained run changes its env only (env.KEY=VALUE)")
        set_dotted(data, assignment)
    return run_config_from_dict(data)


SAVED_HEADER = "# bresa run config; the sha256 of the lines below: "
"""The first line of a saved ``config.yaml`` (``saved_run_text``): a file cut short or with bytes changed since
(a bad copy, a failing disk) would parse as another config, its missing keys at their defaults."""


def saved_run_text(run: RunConfig) -> str:
    """``run`` as a run directory keeps it (``config.yaml``): the YAML, under a line with its checksum."""
    body = yaml.safe_dump(run.to_dict(), sort_keys=False)
    return f"{SAVED_HEADER}{hashlib.sha256(body.encode()).hexdigest()}\n{body}"


def _check_saved_text(path: Path, text: str) -> None:
    """ConfigError where ``text`` (a ``config.yaml``) starts with ``SAVED_HEADER`` and the rest is not what
    it was written as; a file without the line (written before it, or by hand) is taken as it is."""
    first, _, body = text.partition("\n")
    if first.startswith(SAVED_HEADER) and first[len(SAVED_HEADER) :] != hashlib.sha256(body.encode()).hexdigest():
        raise ConfigError(
            f"{path} is damaged or was edited since it was written (cut short, or bytes changed: its first line's "
            "checksum disagrees with the rest); restore it, or delete its first line to take it as it is"
        )


def load_saved_run(path: Path) -> RunConfig:
    """The RunConfig a run saved as ``path`` (its ``config.yaml``); ConfigError when the file is not YAML or
    not the text it was written as."""
    try:
        text = Path(path).read_text()
        _check_saved_text(Path(path), text)
        saved = yaml.safe_load(text)
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    try:
        return run_config_from_dict(saved)
    except ConfigError:
        raise
    except (AttributeError, KeyError, TypeError, ValueError) as exc:  # (ConfigError names a bad value itself)
        why = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ConfigError(f"{path} is not a run's config ({why}); move it away to start afresh") from None


def run_config_from_dict(data: dict[str, Any]) -> RunConfig:
    """The inverse of ``RunConfig.to_dict`` (a run's saved ``config.yaml``). A config saved before
    ``agent.sac_update`` or ``agent.safety_update`` existed is a run trained with autograd, and resumes so."""
    data = dict(data)
    if isinstance(data.get("agent"), dict):
        data["agent"] = {**{key: "autograd" for key in UPDATE_KEYS}, **data["agent"]}
    env = build(TASK_ENV_CONFIGS[data["task"]], data.pop("env"), "env.")
    return dataclasses.replace(build(RunConfig, data, ""), env=env)
