"""``agent.sac_update: explicit`` is autograd's SAC update, to float rounding (``bresa_agent.learning.sac_explicit``)."""

import copy
import logging

import numpy as np
import pytest
import torch
import yaml

from bresa_agent.config import ConfigError, load_run_config, load_saved_run
from bresa_agent.learning.replay_buffer import Batch
from bresa_agent.learning.sac import SAC


def _batch(rng, n, obs_dim, act_dim):
    f = lambda *shape: torch.from_numpy(rng.standard_normal(shape).astype(np.float32))  # noqa: E731
    return Batch(
        obs=f(n, obs_dim),
        action=torch.tanh(f(n, act_dim)),
        reward=f(n),
        cost=(f(n) > 1.0).float(),
        next_obs=f(n, obs_dim),
        done=(f(n) > 1.5).float(),
        next_action=f(n, act_dim),
        has_next_action=torch.zeros(n),
    )


def _pair(obs_dim, act_dim, hidden, auto_alpha, terminal_on_violation):
    made = []
    for update in ("autograd", "explicit"):
        torch.manual_seed(0)
        made.append(
            SAC(
                obs_dim, act_dim, hidden, 0.95, 3e-4, 0.005, 0.2, auto_alpha, 0.01, terminal_on_violation, update=update
            )
        )
    return made


def _tensors(sac):
    return [*sac.actor.parameters(), *sac.critic.parameters(), *sac.critic_target.parameters(), sac.log_alpha]


def _moments(sac):
    opts = [sac.actor_opt, sac.critic_opt, *([sac.alpha_opt] if sac.alpha_opt else [])]
    return [s[k] for opt in opts for s in opt.state.values() for k in ("exp_avg", "exp_avg_sq", "step")]


def _step_both(ref, ex, batch):
    state = torch.random.get_rng_state()
    out_ref = ref.update(batch)
    after_ref = torch.random.get_rng_state()
    torch.random.set_rng_state(state)
    out_ex = ex.update(batch)
    assert torch.equal(torch.random.get_rng_state(), after_ref)  # the same draws of the noise
    return out_ref, out_ex


@pytest.mark.parametrize(
    "obs_dim, act_dim, hidden, auto_alpha, terminal",
    [
        (2, 2, (256, 256), True, False),  # nav
        (9, 3, (64, 48), False, True),  # maze-like shapes, a fixed temperature, violations terminal
    ],
)
def test_each_step_from_the_same_state_matches_autograd(obs_dim, act_dim, hidden, auto_alpha, terminal):
    ref, ex = _pair(obs_dim, act_dim, hidden, auto_alpha, terminal)
    rng = np.random.default_rng(1)
    for step in range(1, 31):
        ex.load_state_dict(copy.deepcopy(ref.state_dict()))
        out_ref, out_ex = _step_both(ref, ex, _batch(rng, 256 if step % 2 else 32, obs_dim, act_dim))
        assert out_ref.keys() == out_ex.keys()
        for key in out_ref:
            assert out_ex[key] == pytest.approx(out_ref[key], rel=1e-4, abs=1e-6), key
        tol = 2e-6 if step == 1 else 2e-7  # Adam's first step is nearly lr * sign(g): rounding shows more
        for a, b in zip(_tensors(ref), _tensors(ex)):
            assert (a - b).abs().max().item() <= tol
        for a, b in zip(_moments(ref), _moments(ex)):
            assert (a - b).abs().max().item() <= 1e-6 * max(1.0, a.abs().max().item())


@pytest.mark.parametrize("fused", [True, False])  # the actor's and critics' optimizers; the temperature's
def test_the_compiled_adam_step_is_torchs(fused):
    """50 steps of ``adam_step`` on the same gradients as torch's Adam (tensors of 3, 1 and 0 dimensions, lr
    changed half-way, the state loaded once), within float rounding: 1e-6 relative on the moments (beta
    rounded before 1 - beta is taken is 1.3e-5 off) and on the parameters (a few ulps)."""
    from bresa_agent.learning.tensor_views import Adam as _Adam

    gen = torch.Generator().manual_seed(5)
    start = [torch.randn(3, 4, 5, generator=gen), torch.randn(7, generator=gen), torch.randn((), generator=gen)]
    ref, ours = [t.clone().requires_grad_() for t in start], [t.clone().requires_grad_() for t in start]
    opt_ref = torch.optim.Adam(ref, lr=3e-4, fused=fused)
    opt_ours = torch.optim.Adam(ours, lr=3e-4, fused=fused)
    stepper = _Adam(opt_ours)

    def close():
        for a, b in zip(ref, ours):
            assert (a - b).abs().max() <= 1e-6 * a.abs().max()
            for key in ("exp_avg", "exp_avg_sq"):
                m, n = opt_ref.state[a][key], opt_ours.state[b][key]
                assert (m - n).abs().max() <= 1e-6 * m.abs().max(), key
            assert opt_ref.state[a]["step"].item() == opt_ours.state[b]["step"].item()
        return True

    for step in range(50):
        if step == 25:
            for opt in (opt_ref, opt_ours):
                opt.param_groups[0]["lr"] = 1e-3
        for a, b in zip(ref, ours):
            a.grad = torch.randn(a.shape, generator=gen) * 1e-2
            b.grad = a.grad.clone()
        opt_ref.step()
        if step == 30:  # new state tensors, as a checkpoint's
            opt_ours.load_state_dict(copy.deepcopy(opt_ours.state_dict()))
        stepper.bind()  # (at the first step, the state is made here)
        stepper.step()
    assert close() and opt_ref.state[ref[0]]["step"].item() == 50.0
    assert all((a - s).abs().max() > 1e-3 for a, s in zip(ref, start))  # they moved
    for a, b in zip(ref, ours):  # a state torch's own step() goes on from
        a.grad, b.grad = torch.ones_like(a), torch.ones_like(b)
    opt_ref.step()
    opt_ours.step()
    assert close()


def test_a_run_of_steps_stays_with_autograd_and_the_checkpoint_is_the_same_kind():
    ref, ex = _pair(2, 2, (256, 256), True, False)
    rng = np.random.default_rng(2)
    for _ in range(20):
        _step_both(ref, ex, _batch(rng, 256, 2, 2))
    assert max((a - b).abs().max().item() for a, b in zip(_tensors(ref), _tensors(ex))) < 1e-3
    # an explicit run's checkpoint resumes under autograd (and back) with the optimizers' state intact
    back = SAC(2, 2, (256, 256), 0.95, 3e-4, 0.005, 0.2, True, 0.01, False)
    back.load_state_dict(copy.deepcopy(ex.state_dict()))
    assert back.actor_opt.state_dict()["state"][0]["step"].item() == 20.0
    batch = _batch(rng, 256, 2, 2)
    _step_both(back, ex, batch)
    assert max((a - b).abs().max().item() for a, b in zip(_tensors(back), _tensors(ex))) < 1e-5


def test_the_explicit_update_is_deterministic_and_moves_every_parameter():
    runs = []
    for _ in range(2):
        torch.manual_seed(3)
        sac = SAC(2, 2, (256, 256), 0.95, 3e-4, 0.005, 0.2, True, 0.01, False, update="explicit")
        before = [t.detach().clone() for t in _tensors(sac)]
        rng = np.random.default_rng(3)
        for _ in range(5):
            sac.update(_batch(rng, 256, 2, 2))
        assert all(not torch.equal(a, b) for a, b in zip(before, _tensors(sac)))
        runs.append(_tensors(sac))
    assert all(torch.equal(a, b) for a, b in zip(*runs))


def test_a_copied_sac_updates_its_own_tensors():
    torch.manual_seed(4)
    sac = SAC(2, 2, (32, 32), 0.95, 3e-4, 0.005, 0.2, True, 0.01, False, update="explicit")
    twin = copy.deepcopy(sac)
    before = [t.detach().clone() for t in _tensors(sac)]
    twin.update(_batch(np.random.default_rng(4), 64, 2, 2))
    assert all(torch.equal(a, b) for a, b in zip(before, _tensors(sac)))
    assert not torch.equal(before[0], twin.actor.trunk[0].weight)


def test_config_names_the_update_autograd_by_default_and_refuses_an_unknown_one():
    assert load_run_config("nav", "bresa").agent.sac_update == "autograd"
    assert load_run_config("maze", "bresa").agent.sac_update == "autograd"
    with pytest.raises(ConfigError, match="agent.sac_update must be one of autograd, explicit, got 'fast'"):
        load_run_config("nav", "bresa", overrides=["agent.sac_update=fast"])


def test_explicit_on_a_shape_it_cannot_run_falls_back_to_autograd_with_one_log_line(caplog):
    run = load_run_config("nav", "bresa", overrides=["agent.hidden=[8, 8, 8]", "agent.sac_update=explicit"])
    assert run.agent.sac_update == "explicit"  # no error: the learner decides
    with caplog.at_level(logging.WARNING, logger="bresa_agent"):
        sac = SAC(2, 2, (8, 8, 8), 0.99, 3e-4, 0.005, 0.2, auto_alpha=True, update="explicit")
    assert sac._explicit is None
    assert [r.getMessage() for r in caplog.records] == [
        "SAC update: the explicit SAC update needs two hidden layers, got 3; using autograd"
    ]
    torch.manual_seed(0)
    twin = SAC(2, 2, (8, 8, 8), 0.99, 3e-4, 0.005, 0.2, auto_alpha=True, update="autograd")
    twin.actor.load_state_dict(sac.actor.state_dict())
    twin.critic.load_state_dict(sac.critic.state_dict())
    twin.critic_target.load_state_dict(sac.critic_target.state_dict())
    batch = _batch(np.random.default_rng(5), 16, 2, 2)
    torch.manual_seed(1)
    got = sac.update(batch)
    torch.manual_seed(1)
    assert got == twin.update(batch)  # autograd's update, exactly


def test_a_run_saved_before_the_setting_existed_resumes_with_autograd(tmp_path):
    saved = load_run_config("nav", "bresa").to_dict()
    del saved["agent"]["sac_update"]
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(saved, sort_keys=False))
    assert load_saved_run(path).agent.sac_update == "autograd"


def test_the_report_counts_a_run_of_either_update_as_the_paper_setup(tmp_path):
    from bresa_agent.experiments.report_groups import run_setup

    def saved(name, overrides=(), drop=False):
        config = load_run_config("nav", "bresa", overrides=list(overrides)).to_dict()
        if drop:
            del config["agent"]["sac_update"]  # a run saved before the setting: autograd's
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
        return tmp_path / name

    assert run_setup(saved("explicit")) == "both"  # nav ships the paper's values
    assert run_setup(saved("autograd", ["agent.sac_update=autograd"])) == "both"
    assert run_setup(saved("before", drop=True)) == "both"
    assert run_setup(saved("other", ["agent.eps_safe=0.5"])) == "other"
