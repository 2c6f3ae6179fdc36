"""``agent.safety_update: explicit`` is autograd's Q_risk and pi_rec updates, to float rounding
(``bresa_agent.learning.safety_explicit``)."""

import copy
import logging

import numpy as np
import pytest
import torch
import yaml

from bresa_agent.config import ConfigError, load_run_config, load_saved_run
from bresa_agent.learning.ddpg import RecoveryPolicy
from bresa_agent.learning.replay_buffer import Batch
from bresa_agent.learning.sac import SAC
from bresa_agent.learning.safety_critic import SafetyCritic

LR = 1e-3


def _batch(rng, n, obs_dim, act_dim, continuation):
    f = lambda *shape: torch.from_numpy(rng.standard_normal(shape).astype(np.float32))  # noqa: E731
    return Batch(
        obs=f(n, obs_dim),
        action=torch.tanh(f(n, act_dim)),
        reward=f(n),
        cost=(f(n) > 1.0).float(),
        next_obs=f(n, obs_dim),
        done=(f(n) > 1.5).float(),
        next_action=torch.tanh(f(n, act_dim)),
        has_next_action=(f(n) > 0).float() if continuation else None,
    )


def _pair(obs_dim, act_dim, hidden, loss):
    made = []
    for update in ("autograd", "explicit"):
        torch.manual_seed(0)
        made.append(
            (
                SafetyCritic(obs_dim, act_dim, hidden, 0.65, LR, 0.005, loss, update),
                RecoveryPolicy(obs_dim, act_dim, hidden, LR, 0.1, update),
            )
        )
    return made


def _params(critic, policy):
    return [*critic.q.parameters(), *policy.actor.parameters()]


def _tensors(critic, policy):
    return [*_params(critic, policy), *critic.q_target.parameters()]


def _moments(critic, policy):
    return [
        s[k] for opt in (critic.opt, policy.opt) for s in opt.state.values() for k in ("exp_avg", "exp_avg_sq", "step")
    ]


def _step(critic, policy, batch, next_action, shield):
    info = critic.update(batch, next_action, shield)
    info.update(policy.update(batch, critic))
    return info


def _kinked(a, b, tol):
    """The share of elements where the two differ by more than ``tol`` of the tensor's largest magnitude."""
    scale = max(a.abs().max().item(), 1e-12)
    return ((a - b).abs() > tol * scale).float().mean().item()


@pytest.mark.parametrize(
    "obs_dim, act_dim, hidden, loss",
    [
        (2, 2, (256, 256), "mse"),  # nav, Recovery RL's loss
        (2, 2, (256, 256), "bce"),
        (9, 3, (64, 48), "mse"),  # maze-like shapes
        (9, 3, (64, 48), "bce"),
    ],
)
def test_each_step_from_the_same_state_matches_autograd(obs_dim, act_dim, hidden, loss):
    """Every one of 24 steps, from the state autograd has reached, with and without the shield and the
    segments' continuation. A pre-activation within rounding of 0 can fall on the other side of a ReLU's
    kink in one of the two: one row's term of that unit's gradient then differs (seen: a first-layer
    pre-activation of 7.5e-9). So the gradients must agree to 1e-5 of their largest magnitude on all but
    0.2% of each tensor's elements, and the parameters to 2e-7 (2e-6 at Adam's first step, nearly
    lr * sign(g)) on all but 0.2%, and to 1e-5 everywhere (a whole step is about lr = 1e-3)."""
    (ref, ref_rec), (ex, ex_rec) = _pair(obs_dim, act_dim, hidden, loss)
    rng = np.random.default_rng(1)
    for step in range(1, 25):
        ex.load_state_dict(copy.deepcopy(ref.state_dict()))
        ex_rec.load_state_dict(copy.deepcopy(ref_rec.state_dict()))
        batch = _batch(rng, 256 if step % 2 else 32, obs_dim, act_dim, continuation=step % 4 < 2)
        n = batch.obs.shape[0]
        next_action, recovery_action = torch.tanh(torch.randn(n, act_dim)), torch.tanh(torch.randn(n, act_dim))
        shield = (recovery_action, 0.3) if step % 3 == 0 else None
        out_ref = _step(ref, ref_rec, batch, next_action, shield)
        out_ex = _step(ex, ex_rec, batch, next_action, shield)
        assert out_ref.keys() == out_ex.keys()
        for key in out_ref:
            assert out_ex[key] == pytest.approx(out_ref[key], rel=1e-4, abs=1e-6), key
        for a, b in zip(_params(ref, ref_rec), _params(ex, ex_rec)):
            assert _kinked(a.grad, b.grad, 1e-5) <= 0.002
        tol = 2e-6 if step == 1 else 2e-7
        for a, b in zip(_tensors(ref, ref_rec), _tensors(ex, ex_rec)):
            diff = (a - b).abs()
            assert (diff > tol).float().mean().item() <= 0.002 and diff.max().item() <= 1e-5
        for a, b in zip(_moments(ref, ref_rec), _moments(ex, ex_rec)):
            assert _kinked(a, b, 1e-5) <= 0.002


def test_the_loss_and_the_targets_move_the_critic_as_autograd_does():
    """Without the recovery policy's step (whose ReLU kinks the test above allows for): 30 steps of Q_risk
    alone from one start, each loss and target, stay within 1e-5 of autograd's parameters."""
    for loss in ("mse", "bce"):
        (ref, _), (ex, _) = _pair(2, 2, (256, 256), loss)
        rng = np.random.default_rng(2)
        for step in range(30):
            batch = _batch(rng, 256, 2, 2, continuation=step % 2 == 0)
            next_action, recovery_action = torch.tanh(torch.randn(256, 2)), torch.tanh(torch.randn(256, 2))
            shield = (recovery_action, 0.3) if step % 3 == 0 else None
            assert ex.update(batch, next_action, shield)["safety/critic_loss"] == pytest.approx(
                ref.update(batch, next_action, shield)["safety/critic_loss"], rel=1e-4
            )
        for a, b in zip(
            [*ref.q.parameters(), *ref.q_target.parameters()], [*ex.q.parameters(), *ex.q_target.parameters()]
        ):
            assert (a - b).abs().max().item() < 1e-5


def test_a_run_of_steps_stays_with_autograd_and_the_checkpoint_resumes_under_either():
    (ref, ref_rec), (ex, ex_rec) = _pair(2, 2, (256, 256), "mse")
    rng = np.random.default_rng(3)
    for _ in range(20):
        batch = _batch(rng, 256, 2, 2, continuation=False)
        next_action = torch.tanh(torch.randn(256, 2))
        _step(ref, ref_rec, batch, next_action, None)
        _step(ex, ex_rec, batch, next_action, None)
    assert max((a - b).abs().max().item() for a, b in zip(_tensors(ref, ref_rec), _tensors(ex, ex_rec))) < 1e-3
    back, back_rec = SafetyCritic(2, 2, (256, 256), 0.65, LR, 0.005), RecoveryPolicy(2, 2, (256, 256), LR, 0.1)
    back.load_state_dict(copy.deepcopy(ex.state_dict()))
    back_rec.load_state_dict(copy.deepcopy(ex_rec.state_dict()))
    assert back_rec.opt.state_dict()["state"][0]["step"].item() == 20.0
    batch, next_action = _batch(rng, 256, 2, 2, continuation=False), torch.tanh(torch.randn(256, 2))
    _step(back, back_rec, batch, next_action, None)
    _step(ex, ex_rec, batch, next_action, None)
    assert max((a - b).abs().max().item() for a, b in zip(_tensors(back, back_rec), _tensors(ex, ex_rec))) < 1e-5


def test_the_reflexs_evaluator_sees_each_explicit_step():
    (_, _), (ex, ex_rec) = _pair(2, 2, (32, 32), "mse")
    obs, action = np.array([0.1, -0.2]), np.array([0.3, 0.4])
    rng = np.random.default_rng(4)
    risks = []
    for _ in range(3):
        _step(ex, ex_rec, _batch(rng, 64, 2, 2, continuation=False), torch.tanh(torch.randn(64, 2)), None)
        with torch.no_grad():
            expected = ex.risk_batch(
                torch.tensor(obs[None], dtype=torch.float32), torch.tensor(action[None], dtype=torch.float32)
            )
        assert ex.risk(obs, action) == pytest.approx(expected.item(), rel=1e-5)
        risks.append(ex.risk(obs, action))
    assert len(set(risks)) == 3  # it moved at every step


def test_copies_update_their_own_tensors_and_another_critic_is_followed():
    (_, _), (ex, ex_rec) = _pair(2, 2, (32, 32), "mse")
    rng = np.random.default_rng(5)
    _step(ex, ex_rec, _batch(rng, 64, 2, 2, continuation=False), torch.tanh(torch.randn(64, 2)), None)
    twin, twin_rec = copy.deepcopy(ex), copy.deepcopy(ex_rec)
    before = [t.detach().clone() for t in _tensors(ex, ex_rec)]
    _step(twin, twin_rec, _batch(rng, 64, 2, 2, continuation=False), torch.tanh(torch.randn(64, 2)), None)
    assert all(torch.equal(a, b) for a, b in zip(before, _tensors(ex, ex_rec)))
    assert not torch.equal(before[0], twin.q.layers[0].weight)
    # pi_rec descends the critic it is given: one policy, stepped on critic ex and then on critic twin,
    # against copies stepped on each alone (the copies bind afresh; the one policy must follow the change)
    first, second = _batch(rng, 64, 2, 2, continuation=False), _batch(rng, 64, 2, 2, continuation=False)
    on_ex, on_twin = copy.deepcopy(ex_rec), copy.deepcopy(ex_rec)
    on_ex.update(first, ex)
    ex_rec.update(first, ex)
    assert all(torch.equal(a, b) for a, b in zip(on_ex.actor.parameters(), ex_rec.actor.parameters()))
    on_twin.load_state_dict(copy.deepcopy(ex_rec.state_dict()))
    on_twin.update(second, twin)
    ex_rec.update(second, twin)
    assert all(torch.equal(a, b) for a, b in zip(on_twin.actor.parameters(), ex_rec.actor.parameters()))
    on_ex.update(second, ex)
    assert not torch.equal(on_ex.actor.net[0].weight, ex_rec.actor.net[0].weight)


def test_the_explicit_updates_are_deterministic_and_move_every_parameter():
    runs = []
    for _ in range(2):
        (_, _), (ex, ex_rec) = _pair(2, 2, (64, 64), "bce")
        before = [t.detach().clone() for t in _tensors(ex, ex_rec)]
        rng = np.random.default_rng(6)
        for _ in range(5):
            _step(ex, ex_rec, _batch(rng, 128, 2, 2, continuation=True), torch.tanh(torch.randn(128, 2)), None)
        assert all(not torch.equal(a, b) for a, b in zip(before, _tensors(ex, ex_rec)))
        runs.append(_tensors(ex, ex_rec))
    assert all(torch.equal(a, b) for a, b in zip(*runs))


def _tied(critic, policy, swap):
    """Q_risk's two members equal but for their weights on the action, and pi_rec's last layer zero, so
    that a = pi_rec(s) = 0 and the members tie at every row while their slopes in a differ. ``swap``
    gives member 0 the other's action weights."""
    with torch.no_grad():
        for layer in critic.q.layers:
            layer.weight[1], layer.bias[1] = layer.weight[0], layer.bias[0]
        first = critic.q.layers[0].weight
        first[1, 2:] = -2.0 * first[0, 2:]
        if swap:
            first[[0, 1], 2:] = first[[1, 0], 2:]
        last = policy.actor.net[-1]
        last.weight.zero_(), last.bias.zero_()


def test_a_tie_between_the_members_takes_the_first_as_torch_does():
    """Where max(sigmoid(Q1), sigmoid(Q2)) ties, torch's max takes member 0, and its gradient flows
    through member 0 alone: so does the explicit step's (``explicit_kernels.grad_action``). With member
    0's action weights swapped for member 1's, the recovery policy's gradient is another one."""
    grads = {}
    for swap in (False, True):
        for update, (critic, policy) in zip(("autograd", "explicit"), _pair(2, 2, (16, 16), "mse")):
            _tied(critic, policy, swap)
            batch = _batch(np.random.default_rng(4), 64, 2, 2, continuation=False)
            with torch.no_grad():
                q = critic.q(batch.obs, policy.actor(batch.obs))
            assert torch.equal(q[0], q[1])  # the tie the test is about
            policy.update(batch, critic)
            grads[swap, update] = [p.grad.clone() for p in policy.actor.net[-1].parameters()]
    for swap in (False, True):
        for a, b in zip(grads[swap, "autograd"], grads[swap, "explicit"]):
            assert a.abs().max() > 1e-4 and torch.allclose(a, b, rtol=1e-4, atol=1e-7)
    assert not torch.allclose(grads[False, "autograd"][0], grads[True, "autograd"][0], rtol=0.1)


def test_config_names_the_update_and_falls_back_where_it_cannot_run(tmp_path, caplog):
    assert load_run_config("nav", "bresa").agent.safety_update == "autograd"
    assert load_run_config("maze", "baseline").agent.safety_update == "autograd"
    with pytest.raises(ConfigError, match="agent.safety_update must be one of autograd, explicit, got 'fast'"):
        load_run_config("nav", "bresa", overrides=["agent.safety_update=fast"])
    assert load_run_config("nav", "bresa", overrides=["agent.hidden=[64, 64, 64]", "agent.safety_update=explicit"])
    with caplog.at_level(logging.WARNING, logger="bresa_agent"):  # a shape it cannot run: autograd, one line each
        critic = SafetyCritic(2, 2, (8, 8, 8), 0.65, LR, 0.005, update="explicit")
        recovery = RecoveryPolicy(2, 2, (8, 8, 8), LR, 0.1, update="explicit")
    assert critic._explicit is None and recovery._explicit is None
    assert [r.getMessage() for r in caplog.records] == [
        "Q_risk update: the explicit safety update needs two hidden layers, got 3; using autograd",
        "pi_rec update: the explicit recovery update needs two hidden layers, got 3; using autograd",
    ]
    for made in (
        lambda: SafetyCritic(2, 2, (8, 8), 0.65, LR, 0.005, update="fast"),
        lambda: RecoveryPolicy(2, 2, (8, 8), LR, 0.1, update="fast"),
        lambda: SAC(2, 2, (8, 8), 0.99, LR, 0.005, 0.2, auto_alpha=True, update="fast"),
    ):
        with pytest.raises(ValueError, match="update must be one of autograd, explicit, got 'fast'"):
            made()
    with pytest.raises(ValueError, match="loss must be one of mse, bce, got 'l1'"):
        SafetyCritic(2, 2, (8, 8), 0.65, LR, 0.005, loss="l1")
    saved = load_run_config("nav", "bresa").to_dict()
    del saved["agent"]["safety_update"]  # a run saved before the setting: autograd's
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    run = load_saved_run(tmp_path / "config.yaml")
    assert run.agent.safety_update == "autograd" and run.agent.sac_update == "autograd"
