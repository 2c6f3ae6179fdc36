"""A batch-1 forward of an ensemble of ReLU MLPs: Q_risk's twin networks at every control tick.

Written once for both hosts of the control loop: the agent's ``SafetyCritic.risk`` (arrays that are views
of the torch weights, so every optimizer step is seen at once) and the controller node's critic (arrays
read from the TorchScript file). One compiled call (numba) normalizes the input and runs every layer of
every member; one instance serves one thread (each layer writes into a buffer of its own).

Why not torch at batch 1: the graph's controller wakes up on every joint state, and after such a wake-up
a TorchScript call runs cold, several times the time of a compiled forward of the same weights
(``bresa bench control`` prints the critic's time per tick).
"""

from __future__ import annotations

from typing import Sequence

import numba as nb
import numpy as np

from bresa_core.small_linalg import JIT


@nb.njit(**JIT)
def _dense(x_m, w_m, b_m, h_m, nonzero, relu) -> None:
    """h_m (fan_out,) <- x_m @ w_m + b_m for one member's layer, and its ReLU where ``relu``."""
    fan_in, fan_out = w_m.shape
    for j in range(fan_out):
        h_m[j] = b_m[0, j]
    # the rows of the non-zero inputs (after a ReLU, about half), gathered without a branch: a branch
    # per input on whether it is zero is mispredicted half the time
    n = 0
    for i in range(fan_in):
        nonzero[n] = i
        n += x_m[i] != 0.0
    # four rows per pass over h_m, added in input order: the sums of the one-row loop, bit for bit
    k = 0
    while k + 4 <= n:
        i0, i1, i2, i3 = nonzero[k], nonzero[k + 1], nonzero[k + 2], nonzero[k + 3]
        w0, w1, w2, w3 = w_m[i0], w_m[i1], w_m[i2], w_m[i3]
        x0, x1, x2, x3 = x_m[i0], x_m[i1], x_m[i2], x_m[i3]
        for j in range(fan_out):
            h_m[j] = (((h_m[j] + x0 * w0[j]) + x1 * w1[j]) + x2 * w2[j]) + x3 * w3[j]
        k += 4
    while k < n:
        w0, x0 = w_m[nonzero[k]], x_m[nonzero[k]]
        for j in range(fan_out):
            h_m[j] += x0 * w0[j]
        k += 1
    if relu:
        for j in range(fan_out):
            if h_m[j] < 0.0:
                h_m[j] = 0.0


@nb.njit(**JIT)
def _forward(first, second, center, scale, weights, biases, hidden, x, sigmoid, out, nonzero) -> float:
    """out (n,) <- every member's output at x = ([first, second] - center) / scale; returns their max
    (NaN if any is NaN). ``nonzero`` (int, >= the widest fan-in): scratch for the indices of a layer's
    non-zero inputs."""
    n_first = first.shape[0]
    for i in range(n_first):
        x[i] = (first[i] - center[i]) / scale[i]
    for i in range(second.shape[0]):
        x[n_first + i] = (second[i] - center[n_first + i]) / scale[n_first + i]
    last = len(weights) - 1
    for layer in range(last + 1):
        w, b, h = weights[layer], biases[layer], hidden[layer]
        for m in range(w.shape[0]):
            _dense(x if layer == 0 else hidden[layer - 1][m], w[m], b[m], h[m], nonzero, layer < last)
    h = hidden[last]
    top = -np.inf
    for m in range(h.shape[0]):
        z = h[m, 0]
        y = 0.5 + 0.5 * np.tanh(0.5 * z) if sigmoid else z  # the sigmoid, without exp's overflow
        out[m] = y
        if y > top or y != y:
            top = y
    return top


class EnsembleMLP:
    """``n`` MLPs with ReLU between layers, evaluated at batch 1 in one compiled call.

    ``layers``: (weight (n, in, out), bias (n, 1, out)) per layer, float32, used as given (no copy); the
    output (n,) is each member's, through a sigmoid when ``sigmoid``. ``input_center`` and ``input_scale``
    (in,) normalize the input first, x = (input - center) / scale (default: none)."""

    def __init__(
        self,
        layers: Sequence[tuple[np.ndarray, np.ndarray]],
        sigmoid: bool,
        input_center: np.ndarray | None = None,
        input_scale: np.ndarray | None = None,
    ):
        if not layers:
            raise ValueError("an ensemble MLP needs at least one layer")
        n, width = layers[0][0].shape[0], layers[0][0].shape[1]
        for i, (w, b) in enumerate(layers):
            if w.ndim != 3 or w.shape[0] != n or w.shape[1] != width or b.shape != (n, 1, w.shape[2]):
                raise ValueError(
                    f"layer {i}: weight {w.shape} and bias {b.shape} do not chain as (n={n}, "
                    f"in={width}, out) and (n, 1, out)"
                )
            if w.dtype != np.float32 or b.dtype != np.float32 or not (w.flags.c_contiguous and b.flags.c_contiguous):
                raise ValueError(f"layer {i}: weight and bias must be C-contiguous float32 arrays")
            width = w.shape[2]
        if width != 1:
            raise ValueError(f"the last layer must have one output per member, got {width}")
        self.weights = list(layers)
        self.sigmoid = sigmoid
        self.in_features = layers[0][0].shape[1]
        center = np.zeros(self.in_features) if input_center is None else np.asarray(input_center, np.float64)
        scale = np.ones(self.in_features) if input_scale is None else np.asarray(input_scale, np.float64)
        if center.shape != (self.in_features,) or scale.shape != (self.in_features,) or not np.all(scale != 0):
            raise ValueError(f"input_center and input_scale must have {self.in_features} values, scale non-zero")
        self._center, self._scale = center.copy(), scale.copy()
        self._w = tuple(w for w, _ in layers)
        self._b = tuple(b for _, b in layers)
        self._h = tuple(np.zeros((n, w.shape[2]), np.float32) for w, _ in layers)
        self._x = np.zeros(self.in_features, np.float32)
        self._nonzero = np.zeros(max(w.shape[1] for w, _ in layers), np.int64)
        self._out = np.zeros(n, np.float64)
        self._none = np.zeros(0)

    def _run(self, first: np.ndarray, second: np.ndarray) -> float:
        if type(first) is not np.ndarray or first.dtype != np.float64:  # (the tick's arrays pass as they are)
            first = np.asarray(first, np.float64)
        if type(second) is not np.ndarray or second.dtype != np.float64:
            second = np.asarray(second, np.float64)
        if first.ndim != 1 or second.ndim != 1 or first.shape[0] + second.shape[0] != self.in_features:
            raise ValueError(f"the input must have {self.in_features} values, got {first.shape} and {second.shape}")
        return _forward(
            first,
            second,
            self._center,
            self._scale,
            self._w,
            self._b,
            self._h,
            self._x,
            self.sigmoid,
            self._out,
            self._nonzero,
        )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x: (in,); returns (n,) member outputs (a new array)."""
        self._run(x, self._none)
        return self._out.copy()

    def max_output(self, first: np.ndarray, second: np.ndarray) -> float:
        """The largest member output at the input (first, second) joined, e.g. the risk max_i Q_i(s, a)
        (NaN if a member's is)."""
        return self._run(first, second)
