"""Both tasks as Gymnasium users meet them: registered ids, ``check_env``, the reflex as an env setting
that wrappers keep, ``render_mode="rgb_array"`` and SB3's SAC through ``gymnasium.make``."""

import logging
import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bresa_core.reflex import Reflex
from bresa_sim.gym_registration import MAZE_ID, NAV_ID  # (importing bresa_sim registers the ids)
from bresa_sim.maze import render as maze_render

SMALL = {NAV_ID: {"horizon": 20}, MAZE_ID: {"horizon": 4, "action_time": 0.03}}
"""make kwargs that keep an episode short (the maze runs 1 kHz MuJoCo ticks per decision)."""
EXPECTED = "symmetric and normalized"  # gymnasium's advice for Box actions; the tasks' spaces are the paper's


def _unexpected(caught) -> list[str]:
    return [str(w.message) for w in caught if EXPECTED not in str(w.message)]


@pytest.mark.parametrize("env_id", [NAV_ID, MAZE_ID])
def test_both_ids_pass_check_env_render_checks_included(env_id, monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)  # (the maze's frames by matplotlib: no GL needed)
    monkeypatch.delenv("DISPLAY", raising=False)
    env = gym.make(env_id, render_mode="rgb_array", **SMALL[env_id])
    assert env.spec.id == env_id and env.unwrapped.spec.kwargs == {**SMALL[env_id], "render_mode": "rgb_array"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # resets, steps, determinism, render in each declared mode, close twice
    assert _unexpected(caught) == []
    env.close()


def test_make_imports_the_package_by_its_module_prefix():
    code = (
        "import gymnasium as gym, sys; assert 'bresa_sim' not in sys.modules; "
        f"env = gym.make('bresa_sim:{NAV_ID}', horizon=3); print(type(env.unwrapped).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["NavEnv"]


def test_bad_make_arguments_name_the_field():
    with pytest.raises(TypeError, match="unknown NavConfig field.*horizn.*known: .*horizon"):
        gym.make(NAV_ID, horizn=3)
    with pytest.raises(ValueError, match="render_mode must be None or one of \\['rgb_array'\\], got 'human'"):
        gym.make(NAV_ID, render_mode="human")
    with pytest.raises(ValueError, match="width must be an integer in \\[16, 4096\\]"):
        gym.make(MAZE_ID, render_mode="rgb_array", width=0)
    with pytest.raises(ValueError, match="horizon must be >= 1"):
        gym.make(NAV_ID, horizon=0)


def _always(state, action) -> float:
    return 1.0


def test_the_reflex_is_an_env_setting_that_wrappers_keep():
    """A user's wrappers pass ``step(a)`` on; the reflex set on ``unwrapped`` fires under them all."""
    env = gym.wrappers.RecordEpisodeStatistics(gym.wrappers.ClipAction(gym.make(NAV_ID, horizon=5)))
    env.reset(seed=0)
    assert env.step(np.array([3.0, 0.0]))[4]["reflex"] is False
    env.unwrapped.set_reflex(Reflex(_always, 0.5))
    _, _, _, _, info = env.step(np.array([3.0, 0.0]))
    assert info["reflex"] is True and info["reason"] == "reflex" and info["minor_steps"] == 0
    env.unwrapped.set_reflex(None)
    assert env.step(np.array([3.0, 0.0]))[4]["reflex"] is False
    with pytest.raises(TypeError, match="reflex must be a bresa_core.reflex.Reflex"):
        env.unwrapped.set_reflex(0.5)


def test_nav_frames_show_the_path_so_far():
    env = gym.make(NAV_ID, render_mode="rgb_array", width=320, height=240, horizon=10)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    for _ in range(3):
        env.step(np.array([3.0, 3.0]))
    later = env.render()
    assert later.shape == (240, 320, 3) and later.dtype == np.uint8
    assert np.count_nonzero(np.any(first != later, axis=2)) > 50  # the path and the point moved
    assert len(env.unwrapped._path.points) == 4
    assert gym.make(NAV_ID).unwrapped._path.points == []  # an env that does not render keeps no path


def test_render_without_a_mode_warns_and_gives_none():
    env = gym.make(NAV_ID, horizon=3, disable_env_checker=True)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert env.render() is None


def test_maze_without_gl_draws_matplotlib_and_says_why_once(monkeypatch, caplog):
    monkeypatch.setenv("MUJOCO_GL", "")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(maze_render, "_said", set())
    frames = []
    with caplog.at_level(logging.WARNING, logger="bresa_sim.maze.render"):
        for _ in range(2):
            env = gym.make(MAZE_ID, render_mode="rgb_array", width=200, height=160, **SMALL[MAZE_ID])
            env.reset(seed=1)
            env.step(np.array([0.03, 0.0, 800.0, 800.0]))
            frames.append(env.render())
            assert env.unwrapped._renderer.backend == "matplotlib"
            env.close()
    said = [r.getMessage() for r in caplog.records if r.name == "bresa_sim.maze.render"]
    assert len(said) == 1 and "no display" in said[0] and "MUJOCO_GL=egl" in said[0]
    for frame in frames:
        assert frame.shape == (160, 200, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frames[0], frames[1])  # same seed, same scene


def test_maze_with_egl_renders_through_mujoco():
    """In a process of its own: MuJoCo reads MUJOCO_GL when it loads its GL context."""
    code = (
        f"import gymnasium as gym, numpy as np, bresa_sim; env = gym.make({MAZE_ID!r}, render_mode='rgb_array', "
        f"width=160, height=120, **{SMALL[MAZE_ID]!r}); env.reset(seed=0); "
        "env.step(np.array([0.03, 0.0, 800.0, 800.0])); f = env.render(); r = env.unwrapped._renderer; "
        "print(r.backend, f.shape, f.dtype, int(f.std() > 5), r.reason); env.close()"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    assert out.returncode == 0, out.stderr
    backend, *rest = out.stdout.split(maxsplit=1)
    if backend != "mujoco":  # (a machine without an EGL driver: the fallback, with the reason)
        pytest.skip(f"no EGL here: {rest}")
    assert rest == ["(120, 160, 3) uint8 1 None\n"]


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")
@pytest.mark.parametrize("env_id, steps", [(NAV_ID, 200), (MAZE_ID, 150)])
def test_sb3_sac_trains_through_gymnasium_make(env_id, steps):
    import torch
    from stable_baselines3 import SAC

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # (small networks: threads only contend)
    try:
        _sac(SAC, env_id, steps)
    finally:
        torch.set_num_threads(threads)


def _sac(SAC, env_id: str, steps: int) -> None:
    """``steps`` decisions of SAC on the registered env, its actor updated from step 50 on."""
    env = gym.make(env_id, **SMALL[env_id])
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=50,
        batch_size=32,
        buffer_size=1_000,
        train_freq=1,
        policy_kwargs={"net_arch": [32, 32]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    before = [p.detach().clone() for p in model.policy.actor.parameters()]
    model.learn(total_timesteps=steps)
    assert model.num_timesteps == steps and model.replay_buffer.size() == steps
    assert any(not np.allclose(b.numpy(), a.detach().numpy()) for b, a in zip(before, model.policy.actor.parameters()))
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
