"""The torch side of the explicit updates: numpy views of a module's tensors for ``explicit_kernels``,
torch's Adam optimizers stepped by its ``adam_step`` on their own state, and where the tensors are (the
views are made again when one moves)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TypeVar

import numpy as np
import torch

from bresa_agent.learning.explicit_kernels import adam_step

T = TypeVar("T")


class Adam:
    """A torch Adam optimizer stepped by ``adam_step`` on numpy views of its tensors (its ``step()`` costs
    several times as long, in its kernel and in Python), so that its ``state_dict`` is torch's own: a
    checkpoint resumes under either update. ``grads``: views to step from, where not the ``.grad``."""

    def __init__(self, opt: torch.optim.Adam, grads: tuple[np.ndarray, ...] | None = None):
        (group,) = opt.param_groups
        if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
            raise ValueError("the explicit updates step plain Adam only (no weight decay, amsgrad or maximize)")
        self.opt, self.params, self.grads = opt, list(group["params"]), grads

    def bind(self) -> None:
        """The views, after making the state as torch's Adam makes it at its first step."""
        opt = self.opt
        for p in self.params:
            if not opt.state[p]:
                opt.state[p].update(
                    step=torch.zeros((), dtype=torch.float32),
                    exp_avg=torch.zeros_like(p),
                    exp_avg_sq=torch.zeros_like(p),
                )
        flat = lambda ts: tuple(t.detach().numpy().reshape(-1) for t in ts)  # noqa: E731 (views)
        self.views = (
            flat(self.params),
            self.grads or flat(p.grad for p in self.params),
            *(flat(opt.state[p][k] for p in self.params) for k in ("exp_avg", "exp_avg_sq", "step")),
        )

    def step(self) -> None:
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        adam_step(*self.views, float(group["lr"]), beta1, beta2, group["eps"])


def f32(t: torch.Tensor) -> np.ndarray:
    """A tensor as a C-contiguous float32 array: its memory where it is one already, else a copy."""
    return np.ascontiguousarray(t.detach().numpy(), np.float32)


def layer_params(layers) -> list[torch.Tensor]:
    """(weight, bias) of each layer (``nn.Linear`` or ``networks.EnsembleLinear``), in order."""
    return [p for layer in layers for p in (layer.weight, layer.bias)]


def views(tensors) -> tuple[np.ndarray, ...]:
    """numpy views (no copies) of the tensors."""
    return tuple(t.detach().numpy() for t in tensors)


def grad_views(params) -> tuple[np.ndarray, ...]:
    """numpy views of the parameters' ``.grad``, made (zeros) where missing."""
    for p in params:
        if p.grad is None:
            p.grad = torch.zeros_like(p)
    return tuple(p.grad.numpy() for p in params)


def where(tensors, params, optimizers) -> tuple[int, ...]:
    """Where the tensors, the parameters' ``.grad`` and the optimizers' state are: views made of them are
    made again when this changes (a copied module, a ``.grad`` set to None, a loaded ``state_dict``)."""
    return (
        *(t.data_ptr() for t in tensors),
        *(-1 if p.grad is None else p.grad.data_ptr() for p in params),
        *(
            s
            for o in optimizers
            if o is not None
            for s in (id(o.state), *(t.data_ptr() for st in o.state.values() for t in st.values()))
        ),
    )


def explicit_or_autograd(make: Callable[[], T], what: str) -> T | None:
    """``make()``, the explicit update, or None (autograd) with one log line where the network's shape
    is one the explicit update does not support (its constructor's ValueError)."""
    try:
        return make()
    except ValueError as e:
        logging.getLogger("bresa_agent").warning("%s update: %s; using autograd", what, e)
        return None


def two_hidden(linears: list, what: str) -> None:
    """ValueError unless ``linears`` are the three layers of a two-hidden-layer network."""
    if len(linears) != 3:
        raise ValueError(f"the explicit {what} update needs two hidden layers, got {len(linears) - 1}")
