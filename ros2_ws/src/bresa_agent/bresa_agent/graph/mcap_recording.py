"""Recording the graph's topics into MCAP, as ``ros2 bag record -s mcap`` writes it (pure: no rclpy).

- ``message_definition("sensor_msgs/msg/JointState")``: the ``ros2msg`` schema text, built like
  rosbag2_storage_mcap's message_definition_cache: the type's ``.msg`` text, then for each nested type
  not seen yet (sorted, depth first) a line of 80 ``=``, ``MSG: pkg/Type`` and its ``.msg`` text.
- ``McapRecording``: an MCAP file of profile ``ros2``: one schema per type, one channel per topic
  (``cdr`` messages, the offered QoS in the channel's ``offered_qos_profiles`` metadata, rosbag2's
  YAML), messages as received (serialized CDR bytes, never deserialized).

The file is written in chunks, and ``flush()`` ends the chunk in progress: a recorder that crashes
leaves every flushed chunk readable by a streaming reader (``mcap recover FILE`` rebuilds the index);
``close()`` writes the summary and the footer, which indexed readers (``ros2 bag``, Foxglove) need.
"""

from __future__ import annotations

import importlib.util
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Mapping, Sequence

import yaml

from bresa_msgs_py.topics import TOPIC_TYPES, TopicNames

PERTURBATION = ("/sim/perturbation", "geometry_msgs/msg/WrenchStamped")
"""The simulator's perturbation input (a wrench on the peg for ``perturbation_duration``)."""
ROSOUT = ("/rosout", "rcl_interfaces/msg/Log")
SEPARATOR = "=" * 80
PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
"""The field type at the start of a .msg line (rosbag2_storage_mcap's MSG_FIELD_TYPE_REGEX)."""
_MAX_DEPTH = 50


@dataclass(frozen=True)
class Topic:
    """One recorded topic: its name, message type (``pkg/msg/Type``) and QoS kind (``qos_for`` key)."""

    name: str
    type: str
    qos: str


def graph_topics(names: TopicNames | None = None, extra: Sequence[tuple[str, str]] = ()) -> list[Topic]:
    """Every topic of the graph: the TopicNames topics, /sim/perturbation and /rosout, then ``extra``
    (``(name, type)`` pairs; one with a listed name replaces its type)."""
    names = names or TopicNames()
    topics = {getattr(names, key): Topic(getattr(names, key), type_, key) for key, type_ in TOPIC_TYPES.items()}
    topics[PERTURBATION[0]] = Topic(*PERTURBATION, "perturbation")
    topics[ROSOUT[0]] = Topic(*ROSOUT, "rosout")
    for name, type_ in extra:
        if not _TYPE_NAME.match(type_):
            raise ValueError(f"topic {name}: {type_!r} is not a message type (pkg/msg/Type)")
        topics[name] = Topic(name, _full_type(type_), topics[name].qos if name in topics else "extra")
    return list(topics.values())


def _full_type(type_name: str) -> str:
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise ValueError(f"{type_name!r} is not a message type (pkg/msg/Type)")
    return f"{match[1]}/msg/{match[2]}"


def msg_file(type_name: str) -> Path:
    """The ``.msg`` file of ``pkg/msg/Type`` (or ``pkg/Type``): ``share/<pkg>/msg/<Type>.msg`` from the
    ament index, else in a prefix above the package's Python module (a venv, an install tree)."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise ValueError(f"{type_name!r} is not a message type (pkg/msg/Type)")
    package, name = match[1], match[2]
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(package)))
    except (ImportError, LookupError, ValueError, OSError):
        pass
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin is not None:
        candidates += [parent / "share" / package for parent in Path(spec.origin).resolve().parents]
    for share in candidates:
        path = share / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise FileNotFoundError(
        f"no definition of {type_name}: share/{package}/msg/{name}.msg is not in the "
        "ament index nor above the package's Python module"
    )


def msg_dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text, as sorted ``pkg/Type`` names."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        type_ = match[1]
        if type_ in PRIMITIVES:
            continue
        found.add(type_ if "/" in type_ else f"{package}/{type_}")
    return sorted(found)


def message_definition(type_name: str, read=lambda t: msg_file(t).read_text()) -> str:
    """The full ``ros2msg`` definition of ``type_name``, as rosbag2 writes it in an MCAP schema."""
    root = _TYPE_NAME.match(type_name)
    if not root:
        raise ValueError(f"{type_name!r} is not a message type (pkg/msg/Type)")
    seen: set[str] = set()

    def text_of(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"definition of {type_name} nests deeper than {_MAX_DEPTH} types")
        text = read(name)
        result = text
        for dep in msg_dependencies(text, _TYPE_NAME.match(name)[1]):
            if dep not in seen:
                seen.add(dep)
                result += f"\n{SEPARATOR}\nMSG: {dep}\n" + text_of(dep, depth - 1)
        return result

    return text_of(f"{root[1]}/{root[2]}", _MAX_DEPTH)


def qos_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """rosbag2's ``offered_qos_profiles`` (metadata version 9): a YAML list of profiles with the keys
    history, depth, reliability, durability, deadline, lifespan, liveliness, liveliness_lease_duration
    (durations as ``{sec, nsec}``) and avoid_ros_namespace_conventions; policies as rmw's names."""
    keys = (
        "history",
        "depth",
        "reliability",
        "durability",
        "deadline",
        "lifespan",
        "liveliness",
        "liveliness_lease_duration",
        "avoid_ros_namespace_conventions",
    )
    out = []
    for profile in profiles:
        missing = [k for k in keys if k not in profile]
        if missing:
            raise ValueError(f"QoS profile lacks {missing}")
        out.append({k: profile[k] for k in keys})
    return yaml.safe_dump(out, sort_keys=False)


class McapRecording:
    """An MCAP file being recorded: ``add_topic`` then ``write`` serialized messages; ``close`` at the end."""

    def __init__(self, output: str | Path | IO[bytes], chunk_size: int = 1 << 20, library: str = "bresa_recorder"):
        """``output``: a new file (an existing one is an error) or a binary stream."""
        from mcap.writer import CompressionType, Writer

        self._file = open(output, "xb") if isinstance(output, (str, Path)) else None
        self._writer = Writer(self._file or output, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=library)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self.counts: dict[str, int] = {}
        """Messages written per topic."""
        self._closed = False

    def add_topic(
        self, topic: str, type_name: str, offered_qos: Sequence[Mapping[str, Any]] = (), definition: str | None = None
    ) -> int:
        """Register ``topic`` of ``pkg/msg/Type`` (the schema once per type); returns its channel id."""
        if topic in self._channels:
            raise ValueError(f"topic {topic} is already recorded")
        type_name = _full_type(type_name)
        if type_name not in self._schemas:
            text = message_definition(type_name) if definition is None else definition
            self._schemas[type_name] = self._writer.register_schema(type_name, "ros2msg", text.encode())
        metadata = {"offered_qos_profiles": qos_yaml(offered_qos)} if offered_qos else {}
        channel = self._writer.register_channel(topic, "cdr", self._schemas[type_name], metadata)
        self._channels[topic] = channel
        self._sequence[channel] = 0
        self.counts[topic] = 0
        return channel

    def write(self, topic: str, data: bytes, log_time: int | None = None, publish_time: int | None = None) -> None:
        """One serialized message of ``topic``; times in ns since the epoch (default: now)."""
        channel = self._channels[topic]
        log_time = time.time_ns() if log_time is None else int(log_time)
        self._sequence[channel] = (self._sequence[channel] + 1) & 0xFFFFFFFF
        self._writer.add_message(
            channel,
            log_time,
            bytes(data),
            log_time if publish_time is None else int(publish_time),
            self._sequence[channel],
        )
        self.counts[topic] += 1

    def flush(self) -> None:
        """End the chunk in progress and hand it to the OS: a crash after this loses nothing before it."""
        if not self._closed:
            self._writer.flush()

    def close(self) -> None:
        """Write the summary and the footer (the file is then complete) and close the file."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        if self._file is not None:
            self._file.flush()
            try:
                os.fsync(self._file.fileno())
            except OSError:
                pass
            self._file.close()

    def __enter__(self) -> "McapRecording":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
