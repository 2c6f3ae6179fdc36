"""The decision loops: Bresa's reflex (Algorithm 1) and the baseline's single check (Eq. 1)."""

import numpy as np
import torch

from bresa_agent.training.decision_loop import run_episode
from bresa_agent.training.seed_run import build_agent
from bresa_sim.nav import NavEnv


def make(small_run, method, **env):
    run = small_run(method)
    env_ = NavEnv(run.env)
    env_.reset(seed=0)
    torch.manual_seed(0)
    return run, env_, build_agent(run, env_, np.random.default_rng(0))


def set_risk_by_x(agent, x_threshold):
    """Set the real critic's weights so that its risk is ~1 when the minor action would end right of
    ``x_threshold`` (env units) and ~0 otherwise."""
    q, norm = agent.safety_critic.q, agent.norm
    with torch.no_grad():
        for layer in q.layers:
            layer.weight.zero_()
            layer.bias.zero_()
        first, last = q.layers[0], q.layers[-1]
        # hidden unit 0 = x_norm + dx * (a_scale / obs_scale) + 2: the next x in obs units, kept positive
        first.weight[:, 0, 0] = 1.0
        first.weight[:, 2, 0] = float(norm.act_scale[0] / norm.obs_scale[0])
        first.bias[:, 0, 0] = 2.0
        for layer in q.layers[1:-1]:
            layer.weight[:, 0, 0] = 1.0
        threshold = float(norm.obs(np.array([x_threshold, 0.0]))[0]) + 2.0
        last.weight[:, 0, 0] = 2000.0
        last.bias[:] = -2000.0 * threshold


class Spy:
    """Records which policy produced each decision (the real policies still act)."""

    def __init__(self, agent):
        self.calls = []
        for name in ("task_action", "recovery_action"):
            real = getattr(agent, name)
            setattr(agent, name, self._wrap(name, real))

    def _wrap(self, name, real):
        def call(*args, **kwargs):
            self.calls.append(name)
            return real(*args, **kwargs)

        return call


def test_bresa_reflex_breaks_the_action_and_hands_over_to_recovery(small_run):
    run, env, agent = make(small_run, "bresa")
    set_risk_by_x(agent, 12.0)  # risky beyond x = 12 (start x = 10)
    agent.task_action = lambda obs, deterministic=False: np.array([3.0, 0.0])  # always toward the wall
    spy = Spy(agent)
    stats = run_episode(env, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=1, learn=True, record=True)
    assert stats.reflexes >= 1 and not stats.violation
    # the decision after a reflex comes from the recovery policy
    assert spy.calls[0] == "task_action"
    assert "recovery_action" in spy.calls
    assert stats.recoveries == spy.calls.count("recovery_action")
    # each decision: from pi_rec exactly when the one before it reflexed (Algorithm 1, line 5)
    reflexed = [bool(row[-1]) for row in stats.actions]
    assert len(spy.calls) == len(reflexed) == stats.decisions and sum(reflexed) == stats.reflexes
    assert spy.calls[1:] == ["recovery_action" if r else "task_action" for r in reflexed[:-1]]
    assert [bool(row[-2]) for row in stats.actions] == [c == "recovery_action" for c in spy.calls]
    # the first action (3, 0) was cut at the risk boundary x = 12: what is stored is the executed
    # part a' = p_1 - p_0 (about 2), not the intended action
    buf = agent.task_buffer
    executed = agent.norm.env_action(buf.action[0].astype(np.float64))
    assert 1.7 < executed[0] < 2.1
    p0, p1 = np.array(env.layout.start), np.array(env.layout.start) + executed
    np.testing.assert_allclose(agent.norm.obs(p0), buf.obs[0], atol=1e-5)
    np.testing.assert_allclose(agent.norm.obs(p1), buf.next_obs[0], atol=1e-5)
    # no minor action of the first decision went beyond the boundary (up to the noise)
    assert max(row[0] for row in stats.trajectory if row[4] == 1) <= 12.0 + 0.1


def test_baseline_never_reflexes_and_checks_once_per_decision(small_run):
    run, env, agent = make(small_run, "baseline")
    set_risk_by_x(agent, 12.0)
    agent.task_action = lambda obs, deterministic=False: np.array([3.0, 0.0])
    risk_calls = []
    real_risk = agent.risk
    agent.risk = lambda s, a: risk_calls.append(1) or real_risk(s, a)
    stats = run_episode(env, agent, reflex=False, eps_safe=run.agent.eps_safe, episode=1, learn=False)
    assert stats.reflexes == 0
    assert len(risk_calls) == stats.decisions  # Eq. (1): one check per decision, none in the control loop
    assert stats.recoveries > 0  # the task action toward the wall was judged risky and replaced


def test_a_reflex_on_the_first_minor_action_executes_nothing(small_run):
    run, env, agent = make(small_run, "bresa")
    set_risk_by_x(agent, -50.0)  # risky everywhere
    stats = run_episode(env, agent, reflex=True, eps_safe=0.3, episode=1, learn=True)
    assert stats.reflexes == stats.decisions == run.env.horizon
    np.testing.assert_allclose(env.state(), env.layout.start)
    assert np.all(agent.task_buffer.action[: stats.decisions] == 0.0)


def test_segments_go_to_the_safety_buffer_only(small_run):
    run = small_run("bresa", extra=["agent.segment_every=5"])
    env = NavEnv(run.env)
    env.reset(seed=0)
    agent = build_agent(run, env, np.random.default_rng(0))
    agent.task_action = lambda obs, deterministic=False: np.array([3.0, 0.0])  # 15 minor actions: 3 segments
    set_risk_by_x(agent, 1000.0)  # never risky: every action runs to its target
    stats = run_episode(env, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=1, learn=True)
    assert stats.reflexes == 0 and stats.decisions >= 2
    assert len(agent.task_buffer) == stats.decisions
    assert len(agent.safety_buffer) == stats.decisions * 4  # the decision's tuple and its 3 segments
    minor = agent.norm.env_action(agent.safety_buffer.action[1:4].astype(np.float64))
    np.testing.assert_allclose(minor, [[0.2, 0.0]] * 3, atol=1e-5)  # each segment's first minor action
    np.testing.assert_allclose(agent.safety_buffer.obs[2], agent.safety_buffer.next_obs[1], atol=1e-6)
    run_episode(env, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=2, learn=False)
    assert env.control_loop.segment_every == 0  # no segments when not learning
    assert agent.safety_buffer.next_action is None  # segment_target policy: no next actions stored


def test_segments_store_their_continuation_when_configured(small_run):
    run = small_run("bresa", extra=["agent.segment_every=5", "agent.segment_target=continuation"])
    env = NavEnv(run.env)
    env.reset(seed=0)
    agent = build_agent(run, env, np.random.default_rng(0))
    agent.task_action = lambda obs, deterministic=False: np.array([3.0, 0.0])  # 15 minor actions: 3 segments
    set_risk_by_x(agent, 1000.0)
    stats = run_episode(env, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=1, learn=True)
    n = stats.decisions * 4
    has = agent.safety_buffer.has_next_action[:n].reshape(stats.decisions, 4)
    assert (has == [0, 1, 1, 0]).all()  # the decision's tuple, two inner segments, the action's last segment
    nxt = agent.norm.env_action(agent.safety_buffer.next_action[1:3].astype(np.float64))
    np.testing.assert_allclose(nxt, [[0.2, 0.0]] * 2, atol=1e-5)  # the next segment's first minor action


def test_task_action_intended_keeps_the_chosen_action_for_sac_and_a_prime_for_q_risk(small_run):
    """``agent.task_action=intended``: the task buffer holds the action chosen, where no reflex cut it; the
    safety buffer the executed a' (the noise of the minor steps moves it off the chosen one); after a reflex
    the task buffer holds a' too. The default (``executed``) stores a' in both."""
    chosen = np.array([3.0, 0.0])
    for task_action in ("executed", "intended"):
        run = small_run("bresa", extra=[f"agent.task_action={task_action}"])
        env = NavEnv(run.env)
        env.reset(seed=0)
        agent = build_agent(run, env, np.random.default_rng(0))
        agent.task_action = lambda obs, deterministic=False: chosen
        set_risk_by_x(agent, 1000.0)  # never risky: every action runs to its end
        stats = run_episode(env, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=1, learn=True)
        n = stats.decisions
        task = agent.norm.env_action(agent.task_buffer.action[:n].astype(np.float64))
        executed = agent.norm.env_action(agent.safety_buffer.action[:n].astype(np.float64))
        assert stats.reflexes == 0 and n >= 2
        assert not np.allclose(executed, chosen, atol=1e-6)  # the noise: a' is not the chosen action
        if task_action == "intended":
            np.testing.assert_allclose(task, np.tile(chosen, (n, 1)), atol=1e-5)
        else:
            np.testing.assert_allclose(task, executed, atol=1e-6)
    set_risk_by_x(agent, -50.0)  # risky everywhere: every action a reflex on its first minor action
    stats = run_episode(env, agent, reflex=True, eps_safe=run.agent.eps_safe, episode=2, learn=True)
    new = agent.task_buffer.action[n : n + stats.decisions]
    assert stats.reflexes == stats.decisions and np.all(new == agent.safety_buffer.action[n : n + stats.decisions])


def test_task_action_must_be_a_known_choice(small_run):
    import pytest

    from bresa_agent.config import ConfigError

    with pytest.raises(ConfigError, match="agent.task_action"):
        small_run("bresa", extra=["agent.task_action=planned"])
