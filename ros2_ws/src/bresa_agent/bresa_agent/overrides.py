"""``--set key=value`` assignments: a dotted key, and a value read as YAML (``agent.eps_safe=0.3``,
``agent={sac_update: autograd}``), as ``bresa train``, ``study``, ``tune`` and ``evaluate`` take them."""

from __future__ import annotations

from typing import Any

import yaml

from bresa_agent.config_error import ConfigError
from bresa_agent.yaml_values import has_dotted


def override_key(assignment: str) -> str:
    """The dotted key of a ``--set key=value`` assignment (``episodes``, ``agent.eps_safe``)."""
    return assignment.partition("=")[0].strip()


def sets_key(assignment: str, key: str) -> bool:
    """Whether a ``--set`` assignment sets the dotted ``key``: by its name (``agent.sac_update=autograd``)
    or in a section it sets whole (``agent={sac_update: autograd}``)."""
    given = override_key(assignment)
    return given == key or (
        key.startswith(given + ".") and has_dotted(override_value(assignment), key[len(given) + 1 :])
    )


def override_value(assignment: str) -> Any:
    """The value of a ``--set key=value`` assignment, read as ``--set`` reads it (YAML); ConfigError if not YAML."""
    node: Any = {}
    set_dotted(node, assignment)
    for part in override_key(assignment).split("."):
        node = node[part]
    return node


def set_dotted(data: dict[str, Any], assignment: str) -> None:
    key, sep, raw = assignment.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set expects key=value, got {assignment!r}")
    node = data
    *parents, leaf = key.strip().split(".")
    for part in parents:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {key}: {part!r} is not a section")
    try:
        node[leaf] = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {key}: {raw!r} is not a YAML value ({str(exc).splitlines()[0]})") from None
