"""Shared loading for the probe scripts (read-only on /work/maze_run)."""
import sys
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)
RUN = Path("/work/maze_run/runs/maze_main/default/bresa")
PROBE = Path("/work/probe")

from bresa_agent.config import load_saved_run  # noqa: E402
from bresa_agent.tasks import make_env  # noqa: E402
from bresa_agent import trainer  # noqa: E402

RUN_CONFIG = load_saved_run(RUN / "config.yaml")


def ckpt_path(seed):
    """Seeds 0 and 4 are still training: their copies in /work/probe; the others as they are."""
    p = PROBE / f"ckpt_seed{seed}.pt"
    return p if p.is_file() else RUN / f"seed_{seed}" / "checkpoint.pt"


def load_agent(seed, env=None):
    env = env if env is not None else make_env(RUN_CONFIG)
    env.reset(seed=seed)
    agent = trainer.build_agent(RUN_CONFIG, env, np.random.default_rng(seed))
    ckpt = trainer.load_checkpoint(ckpt_path(seed))
    agent.load_state_dict(ckpt["agent"])
    return agent, env, ckpt
