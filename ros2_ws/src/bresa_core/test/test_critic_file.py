"""The critic file (``bresa_core.critic_file``): its module gives ``EnsembleMLP``'s risk on the same layers and
normalization, and its ``bresa.json`` says the format, the dimensions, the version and what else it is given."""

import json

import numpy as np
import pytest
import torch

from bresa_core.critic_file import FORMAT, RiskModule, write_critic
from bresa_core.ensemble_mlp import EnsembleMLP


def _layers(rng, sizes, n=2):
    return [
        (
            rng.normal(0.0, 2.0 / np.sqrt(i), (n, i, o)).astype(np.float32),
            rng.normal(0.0, 0.5, (n, 1, o)).astype(np.float32),
        )
        for i, o in zip(sizes[:-1], sizes[1:])
    ]


def test_the_files_module_gives_the_compiled_mlps_risk_and_its_json_says_what_it_holds(tmp_path):
    rng = np.random.default_rng(0)
    layers = _layers(rng, [5, 8, 6, 1])
    center, scale = rng.normal(0.0, 1.0, 5), rng.uniform(0.5, 3.0, 5)
    module = RiskModule(layers, center[:3], scale[:3], center[3:], scale[3:])
    mlp = EnsembleMLP(layers, True, center, scale)
    path = write_critic(tmp_path / "critic.pt", module, 4, gamma_safe=0.9)
    extra = {"bresa.json": ""}
    loaded = torch.jit.load(str(path), _extra_files=extra)
    assert json.loads(extra["bresa.json"]) == {
        "format": FORMAT,
        "obs_dim": 3,
        "act_dim": 2,
        "version": 4,
        "gamma_safe": 0.9,
    }
    s, a = rng.normal(0.0, 3.0, (40, 3)), rng.normal(0.0, 3.0, (40, 2))
    with torch.no_grad():
        risks = loaded(torch.tensor(s, dtype=torch.float32), torch.tensor(a, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(risks, [mlp.max_output(si, ai) for si, ai in zip(s, a)], atol=1e-5)
    assert risks.std() > 0.05 and np.all((risks >= 0.0) & (risks <= 1.0))
    names = set(loaded.state_dict())  # the layout the controller reads into its compiled evaluator
    assert names == {"obs_center", "obs_scale", "act_center", "act_scale"} | {
        f"q.layers.{i}.{p}" for i in range(3) for p in ("weight", "bias")
    }


def test_the_module_copies_its_layers():
    rng = np.random.default_rng(1)
    layers = _layers(rng, [3, 4, 1])
    module = RiskModule(layers, np.zeros(2), np.ones(2), np.zeros(1), np.ones(1))
    before = module(torch.ones(1, 2), torch.ones(1, 1))
    layers[0][0][...] = 0.0
    assert torch.equal(module(torch.ones(1, 2), torch.ones(1, 1)), before)


def test_a_normalization_that_does_not_fit_the_first_layer_is_refused():
    layers = _layers(np.random.default_rng(2), [5, 4, 1])
    with pytest.raises(ValueError, match="the first layer takes 5 inputs, the normalization has 3 \\+ 1"):
        RiskModule(layers, np.zeros(3), np.ones(3), np.zeros(1), np.ones(1))
