"""The compiled pieces that the explicit updates are made of (``sac_explicit``, ``safety_explicit``): the
forward and backward passes of a two-hidden-layer MLP and of one twin-critic member, the gradient through
the min (SAC) or the max of sigmoids (Q_risk) of the twins with respect to the action, torch's Adam step,
Polyak averaging, and the numpy views of torch tensors that they run on.

They work on the tensors' own memory, laid out as torch holds them: an ``nn.Linear`` as (weight (out, in),
bias (out,)), a twin ensemble's layer as (n, in, out) and (n, 1, out) (``networks.EnsembleLinear``). The
products run in the BLAS that numba calls (scipy's OpenBLAS), at torch's rate here.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import torch

JIT = dict(cache=True, nogil=True, boundscheck=False)


@nb.njit(**JIT)
def bias_relu(z, b):
    """z <- relu(z + b), b broadcast over rows."""
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            v = z[i, j] + b[j]
            z[i, j] = v if v > 0.0 else np.float32(0.0)


@nb.njit(**JIT)
def mask_colsum(d, h, gb):
    """d <- d where h > 0, else 0 (ReLU's backward); gb <- the column sums of d (a bias's gradient)."""
    gb[:] = 0.0
    for i in range(d.shape[0]):
        for j in range(d.shape[1]):
            v = d[i, j] if h[i, j] > 0.0 else np.float32(0.0)
            d[i, j] = v
            gb[j] += v


@nb.njit(**JIT)
def _outer_mask_colsum(d, w, h, out, gb):
    """out <- the outer product of d and w where h > 0, else 0 (a last layer's and a ReLU's backward);
    gb <- the column sums of out."""
    gb[:] = 0.0
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            v = d[i] * w[j] if h[i, j] > 0.0 else np.float32(0.0)
            out[i, j] = v
            gb[j] += v


@nb.njit(**JIT)
def mlp_forward(A, s):
    """The MLP of ``A`` = (weight, bias) x 3 at rows ``s``: (first hidden, second hidden, output)."""
    h1 = np.dot(s, A[0].T)
    bias_relu(h1, A[1])
    h2 = np.dot(h1, A[2].T)
    bias_relu(h2, A[3])
    return h1, h2, np.dot(h2, A[4].T) + A[5]


@nb.njit(**JIT)
def mlp_backward(A, gA, s, h1, h2, dout):
    """The gradient of the MLP's parameters into ``gA``, from that of its output ``dout`` at rows ``s``
    (``h1``, ``h2`` its hidden layers there, as ``mlp_forward`` gives them)."""
    gA[4][:] = np.dot(dout.T, h2)
    gA[5][:] = dout.sum(axis=0)
    dh2 = np.dot(dout, A[4])
    mask_colsum(dh2, h2, gA[3])
    gA[2][:] = np.dot(dh2.T, h1)
    dh1 = np.dot(dh2, A[2])
    mask_colsum(dh1, h1, gA[1])
    gA[0][:] = np.dot(dh1.T, s)


@nb.njit(**JIT)
def member_forward(x, weights, biases, k):
    """Critic member k at rows x: (first hidden, second hidden, output (B,)); weights (n, in, out)."""
    z1 = np.dot(x, weights[0][k])
    bias_relu(z1, biases[0][k, 0])
    z2 = np.dot(z1, weights[1][k])
    bias_relu(z2, biases[1][k, 0])
    return z1, z2, np.dot(z2, weights[2][k])[:, 0] + biases[2][k, 0, 0]


@nb.njit(**JIT)
def member_backward(x, z1, z2, dq, W, gW, gb, k):
    """Member k's parameter gradients into ``gW``/``gb`` from that of its output ``dq`` (B, 1) at rows x."""
    gW[2][k] = np.dot(z2.T, dq)
    gb[2][k, 0, 0] = dq.sum()
    dz2 = np.empty_like(z2)
    _outer_mask_colsum(dq[:, 0], W[2][k][:, 0], z2, dz2, gb[1][k, 0])
    gW[1][k] = np.dot(z1.T, dz2)
    dz1 = np.dot(dz2, W[1][k].T)
    mask_colsum(dz1, z1, gb[0][k, 0])
    gW[0][k] = np.dot(x.T, dz1)


@nb.njit(**JIT)
def sigmoid(v):
    """torch.sigmoid of a float32 array, rounded once from double."""
    out = np.empty_like(v)
    for i in range(v.size):
        out[i] = 1.0 / (1.0 + math.exp(-float(v[i])))
    return out


@nb.njit(**JIT)
def grad_action(x, W, b, obs_dim, risk):
    """d/da of the mean over rows of one selected twin member's output at rows x = [s, a], the critics
    held fixed: of -min_k Q_k (SAC's actor loss), or with ``risk`` of max_k sigmoid(Q_k) (Q_risk, the
    recovery policy's loss). Each member back-propagates only the rows where it is the one selected (the
    others' gradient is zero; torch takes the first member on a tie). Also returns the selected values."""
    n = x.shape[0]
    z1a, z2a, qa = member_forward(x, W, b, 0)
    z1b, z2b, qb = member_forward(x, W, b, 1)
    if risk:
        qa, qb = sigmoid(qa), sigmoid(qb)
    first = qa >= qb if risk else qa <= qb
    picked = np.where(first, qa, qb)
    up = np.empty(n, np.float32)  # the gradient of the loss at each row's selected output (before any sigmoid)
    for i in range(n):
        up[i] = (np.float32(1.0 / n) * (np.float32(1.0) - picked[i])) * picked[i] if risk else np.float32(-1.0 / n)
    da = np.zeros((n, x.shape[1] - obs_dim), np.float32)
    rows = np.empty(n, np.int64)
    for k in range(2):
        z1, z2 = (z1a, z2a) if k == 0 else (z1b, z2b)
        m = 0
        for i in range(n):
            if first[i] == (k == 0):
                rows[m] = i
                m += 1
        if m == 0:
            continue
        hidden = z2.shape[1]
        dz2, z1r = np.empty((m, hidden), np.float32), np.empty((m, z1.shape[1]), np.float32)
        for r in range(m):
            i = rows[r]
            for j in range(hidden):
                dz2[r, j] = up[i] * W[2][k, j, 0] if z2[i, j] > 0.0 else np.float32(0.0)
            z1r[r] = z1[i]
        dz1 = np.dot(dz2, W[1][k].T)
        for r in range(m):
            for j in range(dz1.shape[1]):
                if z1r[r, j] <= 0.0:
                    dz1[r, j] = 0.0
        dx = np.dot(dz1, W[0][k][obs_dim:].T)
        for r in range(m):
            da[rows[r]] += dx[r]
    return da, picked


@nb.njit(error_model="numpy", **JIT)  # no zero-division check: the loop vectorizes (AVX2: 8 floats a lane)
def adam_step(params, grads, exp_avgs, exp_avg_sqs, steps, lr, beta1, beta2, eps):
    """``torch.optim.Adam.step()`` (no weight decay, amsgrad or maximize) on flat float32 views of its
    parameters, their gradients and its state, in torch's order: the step count, then exp_avg lerped to
    the gradient, exp_avg_sq decayed and the squared gradient added, and the parameter moved by
    lr / (1 - beta1^t) * exp_avg / (sqrt(exp_avg_sq) / sqrt(1 - beta2^t) + eps)."""
    b2, e = np.float32(beta2), np.float32(eps)
    c1, c2 = np.float32(1.0 - beta1), np.float32(1.0 - beta2)  # in double, then rounded: as torch's
    for k in range(len(params)):
        steps[k][0] += 1
        t = float(steps[k][0])
        step_size = np.float32(lr / (1.0 - beta1 ** t))
        bc2_sqrt = np.float32(math.sqrt(1.0 - beta2 ** t))
        p, g, m, v = params[k], grads[k], exp_avgs[k], exp_avg_sqs[k]
        for i in range(p.size):
            gi = g[i]
            mi = m[i] + c1 * (gi - m[i])
            vi = v[i] * b2 + gi * gi * c2
            m[i], v[i] = mi, vi
            p[i] -= step_size * (mi / (np.sqrt(vi) / bc2_sqrt + e))


@nb.njit(**JIT)
def polyak(TW, Tb, W, b, tau):
    """The target critics <- lerp(target, critic, tau), as ``networks.polyak``."""
    w = np.float32(tau)
    for i in range(len(TW)):
        for tp, p in ((TW[i].ravel(), W[i].ravel()), (Tb[i].ravel(), b[i].ravel())):
            for j in range(tp.size):
                tp[j] += w * (p[j] - tp[j])


class Adam:
    """A torch Adam optimizer stepped by ``adam_step`` on numpy views of its tensors (its ``step()`` costs
    2-3x as long here, in its kernel and in Python), so that its ``state_dict`` is torch's own: a
    checkpoint resumes under either update. ``grads``: views to step from, where not the ``.grad``."""

    def __init__(self, opt: torch.optim.Adam, grads: tuple[np.ndarray, ...] | None = None):
        group, = opt.param_groups
        if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
            raise ValueError("the explicit updates step plain Adam only (no weight decay, amsgrad or maximize)")
        self.opt, self.params, self.grads = opt, list(group["params"]), grads

    def bind(self) -> None:
        """The views, after making the state as torch's Adam makes it at its first step."""
        opt = self.opt
        for p in self.params:
            if not opt.state[p]:
                opt.state[p].update(step=torch.zeros((), dtype=torch.float32), exp_avg=torch.zeros_like(p),
                                    exp_avg_sq=torch.zeros_like(p))
        flat = lambda ts: tuple(t.detach().numpy().reshape(-1) for t in ts)  # noqa: E731 (views)
        self.views = (flat(self.params), self.grads or flat(p.grad for p in self.params),
                      *(flat(opt.state[p][k] for p in self.params) for k in ("exp_avg", "exp_avg_sq", "step")))

    def step(self) -> None:
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        adam_step(*self.views, float(group["lr"]), beta1, beta2, group["eps"])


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
    return (*(t.data_ptr() for t in tensors), *(-1 if p.grad is None else p.grad.data_ptr() for p in params),
            *(s for o in optimizers if o is not None
              for s in (id(o.state), *(t.data_ptr() for st in o.state.values() for t in st.values()))))


def two_hidden(linears: list, what: str) -> None:
    """ValueError unless ``linears`` are the three layers of a two-hidden-layer network."""
    if len(linears) != 3:
        raise ValueError(f"the explicit {what} update needs two hidden layers, got {len(linears) - 1}")
