"""The controller's critic: a critic file (``bresa_core.critic_file``, the agent's export) gives its module's
risk in env units, through the compiled evaluator; another TorchScript module runs as TorchScript; a file
whose module disagrees with its own parameters is refused."""

import json
import re

import numpy as np
import pytest
import torch

from bresa_controller.critic import CriticLoadError, TorchScriptCritic
from bresa_core.critic_file import FORMAT, RiskModule, write_critic

from controller_test_helpers import ACT_CENTER, ACT_SCALE, OBS_CENTER, OBS_SCALE, critic_module


def _save(module: torch.nn.Module, path, obs_dim=12, act_dim=4):
    scripted = torch.jit.trace(module.eval(), (torch.zeros(1, obs_dim), torch.zeros(1, act_dim)))
    meta = {"format": FORMAT, "obs_dim": obs_dim, "act_dim": act_dim, "version": 3}
    torch.jit.save(scripted, str(path), _extra_files={"bresa.json": json.dumps(meta)})
    return path


def _inputs(rng, n=50):
    s = rng.uniform(OBS_CENTER - 2 * OBS_SCALE, OBS_CENTER + 2 * OBS_SCALE, (n, 12))
    a = rng.uniform(ACT_CENTER - ACT_SCALE, ACT_CENTER + ACT_SCALE, (n, 4))
    return s, a


def test_a_critic_file_gives_its_modules_risk_through_the_compiled_evaluator(tmp_path):
    module = critic_module(hidden=(32, 16), gain=3.0)  # weights away from the initial ones: the risks spread out
    critic = TorchScriptCritic(write_critic(tmp_path / "critic.pt", module, 7))
    assert critic.evaluator == "compiled" and critic.version == 7
    s, a = _inputs(np.random.default_rng(1))
    risks = np.array([critic.risk(si, ai) for si, ai in zip(s, a)])
    with torch.no_grad():
        expected = module(torch.tensor(s, dtype=torch.float32), torch.tensor(a, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(risks, expected, atol=1e-5)
    np.testing.assert_allclose(risks, [critic._torchscript_risk(si, ai) for si, ai in zip(s, a)], atol=1e-5)
    assert risks.std() > 0.05  # the check compares risks that differ, not one constant
    # written whole with the usual file mode (mkstemp's 0600 kept another user's controller out)
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "critic.pt").stat().st_mode) == 0o666 & ~umask
    assert [f.name for f in tmp_path.iterdir()] == ["critic.pt"]  # no temporary file left


def test_another_torchscript_module_runs_as_torchscript(tmp_path):
    class Logistic(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.linear = torch.nn.Linear(16, 1)

        def forward(self, obs, action):
            return torch.sigmoid(self.linear(torch.cat([obs, action], -1)))[:, 0]

    torch.manual_seed(1)
    module = Logistic()
    critic = TorchScriptCritic(_save(module, tmp_path / "logistic.pt"))
    assert critic.evaluator == "torchscript"
    s, a = np.random.default_rng(2).normal(size=(2, 12)), np.random.default_rng(3).normal(size=(2, 4))
    with torch.no_grad():
        expected = module(torch.tensor(s, dtype=torch.float32), torch.tensor(a, dtype=torch.float32)).numpy()
    np.testing.assert_allclose([critic.risk(s[i], a[i]) for i in range(2)], expected, atol=1e-6)


def test_a_module_that_disagrees_with_its_own_parameters_is_refused(tmp_path):
    class Halved(RiskModule):  # the export's parameters, another function of them
        def forward(self, obs, action):
            return 0.5 * super().forward(obs, action)

    with pytest.raises(CriticLoadError, match="the compiled evaluator gives"):
        TorchScriptCritic(_save(critic_module(hidden=(32, 16), cls=Halved), tmp_path / "halved.pt"))


@pytest.mark.parametrize(
    "forward, says",
    [
        (lambda obs, action: torch.where(obs.abs().sum(-1) > 0, -1.0, 0.0), "risk -1.0 outside [0, 1] at s = "),
        (lambda obs, action: torch.sigmoid(torch.cat([obs[:, :1], action[:, :1]], -1)), "gives (1, 2) for one (s, a)"),
        (lambda obs, action: torch.sigmoid(obs.sum() * 0.0), "gives () for one (s, a)"),  # 0-d: float(out[0]) fails
    ],
)
def test_a_module_whose_risk_is_not_one_number_in_0_1_is_refused(tmp_path, forward, says):
    """Checked on random (s, a) as well as on zeros: a module that gives 0 there and -1 elsewhere loaded."""

    class Module(torch.nn.Module):
        def forward(self, obs, action):
            return forward(obs, action)

    with pytest.raises(CriticLoadError, match=re.escape(says)) as caught:
        TorchScriptCritic(_save(Module(), tmp_path / "bad.pt"))
    assert "bad.pt" in str(caught.value)


def test_a_file_whose_bytes_changed_after_its_export_is_refused(tmp_path):
    """16 bytes of a weight inverted: ``torch.jit.load`` loads the file, with other weights; its record's
    CRC-32 says so, and the controller refuses it (truncated likewise)."""
    path = write_critic(tmp_path / "critic.pt", critic_module(hidden=(32, 16)), 1)
    whole = path.read_bytes()
    at = whole.index(b"archive/data/0") + 200  # inside the first tensor's record
    path.write_bytes(whole[:at] + bytes(b ^ 0xFF for b in whole[at : at + 16]) + whole[at + 16 :])
    torch.jit.load(str(path))  # (torch's own loader takes it)
    with pytest.raises(CriticLoadError, match=r"cannot load the critic .*critic.pt: its record .* fails its CRC-32"):
        TorchScriptCritic(path)
    path.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(CriticLoadError, match="not a whole zip archive"):
        TorchScriptCritic(path)
