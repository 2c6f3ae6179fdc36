"""bresa_agent.bench.flops: the product FLOPs of a call and the floor they make."""

import pytest
import torch

from bresa_agent.bench.flops import counted_flops, floor_s, matmul_peak_gflops


def test_a_linear_layer_counts_its_multiply_adds_forward_and_backward():
    layer, x = torch.nn.Linear(8, 4), torch.zeros(3, 8)
    assert counted_flops(lambda: layer(x)) == 2 * 3 * 8 * 4
    # backward: the input's and the weight's gradients, one product each
    assert counted_flops(lambda: layer(x.requires_grad_()).sum().backward()) == 3 * 2 * 3 * 8 * 4


def test_elementwise_work_is_not_counted():
    x = torch.randn(64, 64)
    assert counted_flops(lambda: torch.relu(x) + x.exp()) == 0


def test_floor_is_the_flops_over_the_cores_peak():
    # 1000 decisions at 1 GFLOP and 500 pretraining steps at 0.5 GFLOP on 2 cores at 100 GFLOP/s
    assert floor_s(1000, 500, 1e9, 5e8, 100.0, cores=2) == pytest.approx((1000 + 250) / 200)
    with pytest.raises(ValueError, match="peak_gflops"):
        floor_s(1, 0, 1e9, 0, 0.0)
    with pytest.raises(ValueError, match="cores"):
        floor_s(1, 0, 1e9, 0, 100.0, cores=0)


def test_the_peak_rate_is_timed_on_one_thread_and_leaves_the_thread_count_alone():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert 1.0 < matmul_peak_gflops(n=128, seconds=0.05) < 1e5
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_a_runs_update_flops_scale_with_its_batch_and_leave_the_torch_rng_alone():
    from bresa_agent.bench.flops import update_flops
    from bresa_agent.config import load_run_config

    small = ["agent.hidden=[32,32]", "agent.learning_starts=16"]
    run16 = load_run_config("nav", "bresa", overrides=[*small, "agent.batch_size=16"])
    run32 = load_run_config("nav", "bresa", overrides=[*small, "agent.batch_size=32"])
    torch.manual_seed(3)
    before = torch.rand(1)
    torch.manual_seed(3)
    (agent16, safety16), (agent32, safety32) = update_flops(run16), update_flops(run32)
    assert torch.rand(1) == before  # the caller's RNG as it was
    assert 0 < safety16 < agent16 and (agent32, safety32) == (2 * agent16, 2 * safety16)  # every product is per sample


def test_the_count_is_autograds_whichever_sac_update_the_run_takes():
    from bresa_agent.bench.flops import update_flops
    from bresa_agent.config import load_run_config

    small = ["agent.hidden=[32,32]", "agent.learning_starts=16", "agent.batch_size=16"]
    explicit, autograd = (
        update_flops(load_run_config("nav", "bresa", overrides=[*small, f"agent.sac_update={u}"]))
        for u in ("explicit", "autograd")
    )
    assert explicit == autograd and autograd[0] > 2 * autograd[1] * 0.9  # SAC's products are counted, not lost
