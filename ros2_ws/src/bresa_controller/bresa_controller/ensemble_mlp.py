"""A batch-1 numpy forward of an ensemble of ReLU MLPs: Q_risk's twin networks at every control tick.

Written once for both hosts of the control loop: the agent's ``SafetyCritic.risk`` (arrays that are views
of the torch weights, so every optimizer step is seen at once) and the controller node's critic (arrays
read from the TorchScript file). Pure numpy; one instance serves one thread (each layer writes into a
buffer of its own).

Why not torch at batch 1: the graph's controller wakes up on every joint state, and after such a wake-up
(the process slept 0.5 ms) the TorchScript critic took 123-300 us p50 here against 44-85 us for this
forward; back to back, 31-38 us against 24-30 us (``bresa_controller.critic``'s docstring has the run).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np


class EnsembleMLP:
    """``n`` MLPs with ReLU between layers, each layer one batched matmul ((n, 1, in) @ (n, in, out)).

    ``layers``: (weight (n, in, out), bias (n, 1, out)) per layer, used as given (no copy); the output
    (n,) is each member's, through a sigmoid when ``sigmoid``."""

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray]], sigmoid: bool):
        if not layers:
            raise ValueError("an ensemble MLP needs at least one layer")
        n, width = layers[0][0].shape[0], layers[0][0].shape[1]
        for i, (w, b) in enumerate(layers):
            if w.ndim != 3 or w.shape[0] != n or w.shape[1] != width or b.shape != (n, 1, w.shape[2]):
                raise ValueError(f"layer {i}: weight {w.shape} and bias {b.shape} do not chain as (n={n}, "
                                 f"in={width}, out) and (n, 1, out)")
            width = w.shape[2]
        if width != 1:
            raise ValueError(f"the last layer must have one output per member, got {width}")
        self.weights = list(layers)
        self.sigmoid = sigmoid
        self.in_features = layers[0][0].shape[1]
        self._h = [np.empty(b.shape, w.dtype) for w, b in self.weights]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x: (in,); returns (n,) member outputs (a new array). Into preallocated buffers: 20% faster than
        allocating each layer's output, and a batched matmul about 2x faster than einsum at batch 1."""
        h = x[None, None, :]
        last = len(self.weights) - 1
        for i, ((w, b), out) in enumerate(zip(self.weights, self._h)):
            np.matmul(h, w, out=out)
            out += b
            if i < last:
                np.maximum(out, 0.0, out=out)
            h = out
        out = h.reshape(-1)
        return 0.5 + 0.5 * np.tanh(0.5 * out) if self.sigmoid else out.copy()  # the sigmoid, without exp's overflow
