"""The decision loop sets the reflex on ``env.unwrapped``: an episode through a user's Gymnasium
wrappers is the episode of the bare env, and the env's setting is what it was afterwards."""

import gymnasium as gym
import numpy as np
import torch
from test_decision_loop import set_risk_by_x

from bresa_agent.training.decision_loop import run_episode
from bresa_agent.training.seed_run import build_agent
from bresa_sim.nav import NavEnv


def _episode(small_run, wrap):
    run = small_run("bresa")
    env = NavEnv(run.env)
    env.reset(seed=0)
    torch.manual_seed(0)
    agent = build_agent(run, env, np.random.default_rng(0))
    set_risk_by_x(agent, 12.0)  # risky beyond x = 12 (start x = 10): the reflex fires on the way there
    agent.task_action = lambda obs, deterministic=False: np.array([3.0, 0.0])
    outer = gym.wrappers.RecordEpisodeStatistics(gym.wrappers.ClipAction(env)) if wrap else env
    stats = run_episode(outer, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=1, learn=False, record=True)
    return stats, env


def test_an_episode_through_wrappers_is_the_bare_envs_and_leaves_the_setting_as_it_was(small_run):
    bare, env_bare = _episode(small_run, wrap=False)
    wrapped, env_wrapped = _episode(small_run, wrap=True)
    assert bare.reflexes >= 1 and bare.recoveries >= 1
    assert bare.row() == wrapped.row() and bare.trajectory == wrapped.trajectory
    for env in (env_bare, env_wrapped):
        assert env.reflex is None and env.recovery is False  # restored: a plain step(a) runs no reflex
