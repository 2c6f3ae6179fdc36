"""bresa_controller.critic_updates: the agent's critic files loaded in order off the tick, newest kept."""

import threading

import pytest
import torch

from bresa_controller.critic_updates import CriticUpdates

from controller_test_helpers import write_test_critic


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    """``export(version)``: a critic file (random 32-16 networks) as version ``version``."""
    out = tmp_path_factory.mktemp("critics")
    return lambda version: str(write_test_critic(out / f"critic_{version}.pt", version, hidden=(32, 16)))


def _updates(critic=None):
    said = []
    return CriticUpdates(critic, lambda level, message: said.append((level, message))), said


def test_updates_load_in_order_and_an_older_version_is_skipped(export):
    updates, said = _updates()
    assert updates.critic is None and not updates.loading
    for version in (2, 5, 3):
        updates.put(export(version), version)
    assert updates.loading  # until the queue is empty (an action waits for the first critic meanwhile)
    assert updates.wait_idle(30.0) and not updates.loading
    assert updates.critic.version == 5
    assert [level for level, _ in said] == ["info"] * 3
    assert "version 3 skipped: version 5 is newer" in said[-1][1]


def test_a_file_that_fails_to_load_keeps_the_previous_critic(export, tmp_path):
    updates, said = _updates()
    updates.put(export(1), 1)
    assert updates.wait_idle(30.0)
    before = updates.critic
    (tmp_path / "broken.pt").write_bytes(b"not a torchscript file")
    updates.put(str(tmp_path / "broken.pt"), 9)
    assert updates.wait_idle(30.0)
    assert updates.critic is before and said[-1][0] == "error" and "keeping the previous critic" in said[-1][1]


def test_updates_from_several_threads_all_load_before_idle(export):
    updates, _ = _updates()
    paths = {v: export(v) for v in range(1, 9)}
    threads = [threading.Thread(target=updates.put, args=(paths[v], v)) for v in paths]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert updates.wait_idle(60.0) and not updates.loading and updates.critic.version == 8


def test_a_version_that_is_no_integer_is_refused(export, tmp_path):
    import json

    extra = {"bresa.json": ""}
    module = torch.jit.load(export(1), _extra_files=extra)
    meta = dict(json.loads(extra["bresa.json"]), version="seven")
    torch.jit.save(module, str(tmp_path / "bad_version.pt"), _extra_files={"bresa.json": json.dumps(meta)})
    updates, said = _updates()
    updates.put(str(tmp_path / "bad_version.pt"), 7)
    assert updates.wait_idle(30.0) and updates.critic is None
    assert said[-1][0] == "error" and "version 'seven' in bresa.json, expected an integer" in said[-1][1]


def test_any_failure_of_an_update_keeps_the_loader_going(export):
    """Not only a bad file: here the log callback fails once (as rclpy's logger may while it shuts down).
    The loader thread lives on: ``loading`` ends and the next update loads."""
    said = []

    def log(level, message):
        said.append((level, message))
        if len(said) == 1:
            raise RuntimeError("logger gone")

    updates = CriticUpdates(None, log)
    updates.put(export(1), 1)
    assert updates.wait_idle(30.0) and not updates.loading
    assert said[-1][0] == "error" and "RuntimeError: logger gone" in said[-1][1]
    updates.put(export(2), 2)
    assert updates.wait_idle(30.0) and updates.critic.version == 2
