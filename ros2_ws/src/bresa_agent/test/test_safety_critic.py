"""The safety critic's TD target (Recovery RL): c + (1 - c) * gamma_safe * max_i Q'_i(s', pi_task(s'))."""

import numpy as np
import pytest
import torch

from bresa_agent.learning.networks import TwinQ
from bresa_agent.learning.replay_buffer import Batch, ReplayBuffer, Transition
from bresa_agent.learning.safety_critic import SafetyCritic, risk_report, roc_auc


def test_td_target_and_update_direction():
    torch.manual_seed(0)
    critic = SafetyCritic(2, 2, (32, 32), gamma_safe=0.65, lr=3e-3, tau=0.0)  # tau 0: a fixed target net
    obs = torch.tensor([[0.1, 0.2], [0.3, -0.4], [0.0, 0.5]])
    act = torch.tensor([[0.1, 0.0], [0.0, 0.1], [0.2, 0.2]])
    nxt = obs + act
    next_action = torch.tensor([[0.5, 0.5], [-0.5, 0.5], [0.0, 0.0]])
    cost = torch.tensor([0.0, 1.0, 0.0])
    done = torch.tensor([0.0, 0.0, 1.0])  # the third reached the goal: no future risk
    batch = Batch(obs, act, torch.zeros(3), cost, nxt, done)
    with torch.no_grad():
        q_next = critic.q_target(nxt, next_action).max(0).values  # risk = max of the twins
        expected = torch.tensor([0.65 * q_next[0].item(), 1.0, 0.0])
        loss = (critic.q(obs, act) - expected).pow(2).mean(1).sum().item()
    info = critic.update(batch, next_action)
    assert abs(info["safety/critic_loss"] - loss) < 1e-6  # the loss is the MSE to exactly this target
    for _ in range(1500):
        critic.update(batch, next_action)
    with torch.no_grad():
        np.testing.assert_allclose(critic.q(obs, act).numpy(), expected.expand(2, 3).numpy(), atol=0.03)


def test_shielded_target_takes_the_recovery_action_where_pi_task_is_risky():
    torch.manual_seed(3)
    critic = SafetyCritic(2, 2, (32, 32), gamma_safe=0.65, lr=3e-3, tau=0.0)
    g = torch.Generator().manual_seed(0)
    obs, act = torch.randn(64, 2, generator=g), 0.1 * torch.randn(64, 2, generator=g)
    nxt = obs + act
    task_action, recovery_action = torch.randn(64, 2, generator=g), torch.randn(64, 2, generator=g)
    cost = (torch.rand(64, generator=g) < 0.2).float()
    batch = Batch(obs, act, torch.zeros(64), cost, nxt, torch.zeros(64))
    with torch.no_grad():
        q_task = critic.q_target(nxt, task_action).max(0).values
        q_recovery = critic.q_target(nxt, recovery_action).max(0).values
        eps_safe = q_task.median().item()  # about half of pi_task's next actions are risky
        shielded = torch.where(q_task > eps_safe, q_recovery, q_task)
        assert 20 < int((q_task > eps_safe).sum()) < 44 and not torch.allclose(shielded, q_task)
        expected = cost + (1 - cost) * 0.65 * shielded
        loss = (critic.q(obs, act) - expected).pow(2).mean(1).sum().item()
    info = critic.update(batch, task_action, shield=(recovery_action, eps_safe))
    assert abs(info["safety/critic_loss"] - loss) < 1e-6


def test_a_segment_stored_with_its_continuation_bootstraps_from_it():
    torch.manual_seed(5)
    critic = SafetyCritic(2, 2, (32, 32), gamma_safe=0.65, lr=3e-3, tau=0.0)
    buffer = ReplayBuffer(2, 2, 16)
    g = np.random.default_rng(0)
    for k in range(8):  # decision tuples without a next action, segments with one
        t = Transition(g.normal(size=2), 0.1 * g.normal(size=2), 0.0, float(k == 3), g.normal(size=2), 0.0)
        buffer.add(t, g.normal(size=2) if k % 2 else None)
    batch = buffer.sample(8, np.random.default_rng(1))
    assert batch.has_next_action is not None and 0 < batch.has_next_action.sum() < 8
    task_action = torch.randn(8, 2)
    with torch.no_grad():
        q_task = critic.q_target(batch.next_obs, task_action).max(0).values
        q_continued = critic.q_target(batch.next_obs, batch.next_action).max(0).values
        q_next = torch.where(batch.has_next_action > 0.5, q_continued, q_task)
        expected = batch.cost + (1 - batch.cost) * 0.65 * q_next
        loss = (critic.q(batch.obs, batch.action) - expected).pow(2).mean(1).sum().item()
    info = critic.update(batch, task_action)
    assert abs(info["safety/critic_loss"] - loss) < 1e-6
    # the next actions survive a checkpoint; a buffer that never stored one samples none
    restored = ReplayBuffer(2, 2, 16)
    restored.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(restored.next_action[:8], buffer.next_action[:8])
    np.testing.assert_array_equal(restored.has_next_action[:8], buffer.has_next_action[:8])
    plain = ReplayBuffer(2, 2, 4)
    plain.add(Transition(np.zeros(2), np.zeros(2), 0.0, 0.0, np.zeros(2), 0.0))
    assert plain.sample(2, np.random.default_rng(0)).next_action is None and "next_action" not in plain.state_dict()


def test_bce_loss_keeps_its_gradient_where_the_sigmoid_has_saturated():
    obs, act = torch.tensor([[0.2, -0.1]] * 8), torch.tensor([[0.3, 0.0]] * 8)
    batch = Batch(obs, act, torch.zeros(8), torch.ones(8), obs, torch.zeros(8))  # violations: target 1
    grads = {}
    for loss in ("mse", "bce"):
        torch.manual_seed(4)
        critic = SafetyCritic(2, 2, (32, 32), gamma_safe=0.65, lr=1e-3, tau=0.005, loss=loss)
        with torch.no_grad():
            critic.q.layers[-1].bias.fill_(-30.0)  # rates everything ~1e-13, as after many safe targets
            logits = critic.q.logits(obs, act)
        info = critic.update(batch, act)
        grads[loss] = critic.q.layers[-1].bias.grad.abs().max().item()
        if loss == "bce":  # the cross-entropy of the logits against the target, summed over the twins
            expected = 2 * torch.nn.functional.binary_cross_entropy_with_logits(logits, torch.ones_like(logits)).item()
            assert abs(info["safety/critic_loss"] - expected) < 1e-3 * expected
    assert grads["mse"] < 1e-9  # 2 (q - 1) q (1 - q): nothing left to learn the violation from
    assert grads["bce"] > 0.5  # q - 1


def test_agent_passes_the_shield_only_when_configured(monkeypatch):
    from bresa_agent.config import AgentConfig
    from bresa_agent.learning.agent import Agent, Normalizer

    for target in ("task", "shielded"):
        config = AgentConfig(hidden=(16, 16), batch_size=8, eps_safe=0.3, risk_target=target)
        agent = Agent(
            config, Normalizer(-np.ones(2), np.ones(2), -np.ones(2), np.ones(2)), 2, 2, np.random.default_rng(0)
        )
        for k in range(16):
            agent.observe(
                Transition(np.full(2, 0.1 * k), np.zeros(2), 0.0, float(k % 4 == 0), np.full(2, 0.1 * k), 0.0)
            )
        seen = []
        real_update = agent.safety_critic.update
        monkeypatch.setattr(
            agent.safety_critic,
            "update",
            lambda batch, next_action, shield=None: seen.append(shield) or real_update(batch, next_action, shield),
        )
        agent.update_safety()
        if target == "task":
            assert seen == [None]
        else:
            ((recovery_action, eps_safe),) = seen
            assert eps_safe == 0.3 and recovery_action.shape == (8, 2)


def test_recovery_target_bootstraps_from_pi_rec_and_tau_safe_averages_q_risk_alone(monkeypatch):
    """``risk_target: recovery``: Q_risk's target takes pi_rec(s'), unshielded; ``tau_safe`` is Q_risk's own
    Polyak rate (SAC's target still moves at ``tau``), and unset it is ``tau``."""
    from bresa_agent.config import AgentConfig
    from bresa_agent.learning.agent import Agent, Normalizer

    assert AgentConfig(tau=0.01).safety_tau == 0.01 and AgentConfig(tau=0.01, tau_safe=2e-4).safety_tau == 2e-4
    config = AgentConfig(hidden=(16, 16), batch_size=8, risk_target="recovery", tau=0.005, tau_safe=2e-4)
    agent = Agent(config, Normalizer(-np.ones(2), np.ones(2), -np.ones(2), np.ones(2)), 2, 2, np.random.default_rng(0))
    for k in range(16):
        agent.observe(Transition(np.full(2, 0.1 * k), np.zeros(2), 0.0, float(k % 4 == 0), np.full(2, -0.1 * k), 0.0))
    assert (agent.safety_critic.tau, agent.task_policy.tau) == (2e-4, 0.005)
    seen = []
    real_update = agent.safety_critic.update

    def update(batch, next_action, shield=None):  # pi_rec(s') as it is when Q_risk's target is made
        with torch.no_grad():
            seen.append((agent.recovery_policy.actor(batch.next_obs), next_action, shield))
        return real_update(batch, next_action, shield)

    monkeypatch.setattr(agent.safety_critic, "update", update)
    q, target = agent.safety_critic.q, agent.safety_critic.q_target
    before = [p.detach().clone() for p in target.parameters()]
    agent.update_safety()
    ((recovery_action, next_action, shield),) = seen
    assert shield is None and torch.equal(next_action, recovery_action)
    for old, new, live in zip(before, target.parameters(), q.parameters()):
        assert torch.allclose(new, old + 2e-4 * (live.detach() - old), atol=1e-7)
    assert any(not torch.equal(old, new) for old, new in zip(before, target.parameters()))


def test_risk_fast_path_matches_the_network_and_sees_updates():
    torch.manual_seed(1)
    critic = SafetyCritic(2, 2, (32, 32), gamma_safe=0.65, lr=1e-2, tau=0.005)
    s, a = np.array([0.2, -0.3]), np.array([0.05, 0.0])
    with torch.no_grad():
        net = critic.risk_batch(
            torch.tensor(np.array([s]), dtype=torch.float32), torch.tensor(np.array([a]), dtype=torch.float32)
        )
    assert abs(critic.risk(s, a) - net.item()) < 1e-5
    buf = ReplayBuffer(2, 2, 100)
    for _ in range(64):
        buf.add(Transition(s, a, 0.0, 1.0, s, 0.0))
    rng = np.random.default_rng(0)
    before = critic.risk(s, a)
    for _ in range(20):
        critic.update(buf.sample(32, rng), torch.zeros(32, 2))
    assert critic.risk(s, a) > before + 0.1  # the numpy view follows the optimizer's in-place steps


def test_numpy_forward_matches_torch_and_returns_fresh_arrays():
    torch.manual_seed(2)
    for sigmoid in (True, False):
        q = TwinQ(3, 2, (16, 8, 4), sigmoid=sigmoid)
        fast = q.numpy_forward()
        x = np.random.default_rng(0).normal(size=(2, 5)).astype(np.float32)
        first = fast(x[0])
        second = fast(x[1])  # the layer buffers are reused: the first result must not change
        with torch.no_grad():
            expected = q(torch.from_numpy(x[:, :3]), torch.from_numpy(x[:, 3:])).numpy()  # (2 members, 2 inputs)
        np.testing.assert_allclose(first, expected[:, 0], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(second, expected[:, 1], rtol=1e-5, atol=1e-6)


def test_batches_keep_a_share_of_violations():
    buf = ReplayBuffer(1, 1, 1000)
    for k in range(1000):
        buf.add(Transition([k], [0.0], 0.0, float(k % 100 == 0), [k], 0.0))
    batch = buf.sample(200, np.random.default_rng(0), violation_share=0.25)
    assert batch.cost.mean().item() >= 0.25
    assert buf.sample(200, np.random.default_rng(0)).cost.mean().item() < 0.1


def test_roc_auc_counts_ties_half_and_matches_the_pairwise_definition():
    assert roc_auc([0.1, 0.2, 0.8, 0.9], [0, 0, 1, 1]) == 1.0
    assert roc_auc([0.9, 0.8, 0.2, 0.1], [0, 0, 1, 1]) == 0.0
    assert roc_auc([0.5, 0.5, 0.5], [0, 1, 0]) == 0.5
    assert np.isnan(roc_auc([0.1, 0.2], [0, 0]))
    rng = np.random.default_rng(0)
    scores, labels = rng.integers(0, 5, 300) / 4.0, rng.random(300) < 0.3  # many ties
    pos, neg = scores[labels], scores[~labels]
    pairwise = ((pos[:, None] > neg[None, :]) + 0.5 * (pos[:, None] == neg[None, :])).mean()
    assert roc_auc(scores, labels) == pytest.approx(pairwise, abs=1e-12)


def test_risk_report_of_labelled_tuples():
    risk = np.array([0.1, 0.2, 0.5, 0.9, 0.95])
    report = risk_report(risk, np.array([0, 0, 0, 1, 1.0]), eps_safe=0.3)
    assert report == {
        "risk_auc": 1.0,
        "risk_safe_p50": 0.2,
        "risk_violation_p50": 0.925,
        "safe_above_eps": pytest.approx(1 / 3),
    }


def test_a_wrapped_buffer_loaded_into_a_larger_one_keeps_every_row_and_adds_after_the_newest():
    small = ReplayBuffer(1, 1, 4)
    for k in range(6):  # wraps: rows hold 4, 5, 2, 3 and the next write goes to row 2
        small.add(Transition(np.array([k]), np.array([0.0]), 0.0, float(k == 3), np.array([k]), 0.0))
    big = ReplayBuffer(1, 1, 8)
    big.load_state_dict(small.state_dict())
    big.add(Transition(np.array([99]), np.array([0.0]), 0.0, 0.0, np.array([99]), 0.0))
    assert big.size == 5
    np.testing.assert_array_equal(big.obs[:5, 0], [2, 3, 4, 5, 99])  # oldest first, none lost, no zero row
    np.testing.assert_array_equal(big.obs[big.violations(), 0], [3])
    same = ReplayBuffer(1, 1, 4)  # the same capacity: the rows and the next write as they were
    same.load_state_dict(small.state_dict())
    same.add(Transition(np.array([7]), np.array([0.0]), 0.0, 0.0, np.array([7]), 0.0))
    np.testing.assert_array_equal(same.obs[:, 0], [4, 5, 7, 3])


def test_q_risk_and_pi_rec_never_read_the_safety_buffers_rewards(small_run):
    """The offline cache key leaves the reward-only settings out (``bresa_sim.cmdp.REWARD_ONLY``) because the
    safety buffer's learners read the constraint, never the reward: the same updates with every reward of
    the buffer changed give the same Q_risk and pi_rec, bit for bit."""
    from bresa_agent.training.seed_run import build_agent
    from bresa_sim.nav import NavEnv

    run = small_run("bresa")
    params = []
    for rewards in ("as stored", "changed"):
        env = NavEnv(run.env)
        env.reset(seed=0)
        torch.manual_seed(0)
        agent = build_agent(run, env, np.random.default_rng(0))
        g = np.random.default_rng(1)
        for k in range(300):
            obs = g.uniform(0, 80, 2)
            agent.observe_safety(Transition(obs, g.uniform(-3, 3, 2), -float(k), float(k % 7 == 0), obs + 1.0, 0.0))
        if rewards == "changed":
            n = len(agent.safety_buffer)
            agent.safety_buffer.reward[:n] = g.normal(0.0, 100.0, n)
        torch.manual_seed(1)
        for _ in range(5):
            agent.update_safety()
        params.append(
            [
                p.detach().clone()
                for net in (agent.safety_critic.q, agent.recovery_policy.actor)
                for p in net.parameters()
            ]
        )
    assert all(torch.equal(a, b) for a, b in zip(*params)) and len(params[0]) > 0
