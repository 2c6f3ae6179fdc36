"""Every compiled kernel of the explicit updates (``sac_explicit``, ``safety_explicit``), in one module:
numba's cache (``cache=True``) checks only the file that a kernel is defined in, not the files of the
kernels it calls, which it compiles in; so a kernel that called one in another file would run stale code
after an edit of that file alone. Nothing here reads another module's globals for the same reason (the
actor's log-std bounds come in as arguments).

The pieces: the forward and backward passes of a two-hidden-layer MLP and of one twin-critic member, the
gradient through the min (SAC) or the max of sigmoids (Q_risk) of the twins with respect to the action,
torch's Adam step and Polyak averaging; then SAC's two calls and the safety update's. They work on the
tensors' own memory, laid out as torch holds them: an ``nn.Linear`` as (weight (out, in), bias (out,)), a
twin ensemble's layer as (n, in, out) and (n, 1, out) (``networks.EnsembleLinear``). The products run in
the BLAS that numba calls (scipy's OpenBLAS), at torch's rate here.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

JIT = dict(cache=True, nogil=True, boundscheck=False)
HALF_LOG_2PI, LOG2 = 0.5 * math.log(2.0 * math.pi), math.log(2.0)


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
        step_size = np.float32(lr / (1.0 - beta1**t))
        bc2_sqrt = np.float32(math.sqrt(1.0 - beta2**t))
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


# -- SAC (``sac_explicit``) ----------------------------------------------------------------------


@nb.njit(**JIT)
def _squashed(out, eps, act_dim, log_std_min, log_std_max):
    """The squashed Gaussian at the actor head's rows ``out`` (B, 2 act_dim) and noise ``eps``: (a, u,
    std, tanh of the raw log-std, log pi(a)), as ``SquashedGaussianActor.sample``."""
    n = out.shape[0]
    a, u = np.empty((n, act_dim), np.float32), np.empty((n, act_dim), np.float32)
    std, t = np.empty((n, act_dim), np.float32), np.empty((n, act_dim), np.float32)
    logp = np.empty(n, np.float32)
    for i in range(n):
        acc = 0.0
        for j in range(act_dim):
            tj = math.tanh(out[i, act_dim + j])
            log_std = log_std_min + 0.5 * (log_std_max - log_std_min) * (tj + 1.0)
            s = math.exp(log_std)
            e = eps[i, j]
            uj = out[i, j] + s * e
            x = -2.0 * uj
            softplus = x if x > 20.0 else math.log1p(math.exp(x))  # torch's softplus threshold
            acc += -0.5 * e * e - log_std - HALF_LOG_2PI - 2.0 * (LOG2 - uj - softplus)
            a[i, j], u[i, j], std[i, j], t[i, j] = math.tanh(uj), uj, s, tj
        logp[i] = acc
    return a, u, std, t, logp


@nb.njit(**JIT)
def _critic_grad(x, target, W, b, gW, gb):
    """Both members' squared-error loss to ``target`` (the sum over members of the mean over rows) and
    its gradient into ``gW``/``gb``."""
    n = x.shape[0]
    loss = 0.0
    for k in range(W[0].shape[0]):
        z1, z2, q = member_forward(x, W, b, k)
        dq = np.empty((n, 1), np.float32)
        s = 0.0
        for i in range(n):
            e = q[i] - target[i]
            s += e * e
            dq[i, 0] = 2.0 * e / n
        loss += s / n
        member_backward(x, z1, z2, dq, W, gW, gb, k)
    return loss


@nb.njit(**JIT)
def critic_grad(
    A,
    W,
    b,
    gW,
    gb,
    TW,
    Tb,
    alpha,
    obs,
    act,
    rew,
    nobs,
    terminal,
    eps_next,
    eps,
    gamma,
    reward_scale,
    scratch,
    log_std_min,
    log_std_max,
):
    """The critics' loss to the soft Bellman target and its gradient (``SAC.update``'s first half). ``A``
    the actor's (weight (out, in), bias) x 3 as nn.Linear holds them, ``W``/``b`` the twin critics'
    (n, in, out)/(n, 1, out) per layer, ``TW``/``Tb`` their targets. The actor's forward at s and s' runs
    here as one product; ``scratch`` keeps its s rows for ``actor_grad``: (h1, h2, head). The log-std
    bounds are ``networks``' (``SquashedGaussianActor``)."""
    n, obs_dim = obs.shape
    act_dim = act.shape[1]
    s2 = np.empty((2 * n, obs_dim), np.float32)  # the actor, not yet stepped, at s' and s at once
    s2[:n], s2[n:] = nobs, obs
    h1, h2, out = mlp_forward(A, s2)
    scratch[0][:] = h1[n:]
    scratch[1][:] = h2[n:]
    scratch[2][:] = out[n:]
    next_a, _, _, _, next_logp = _squashed(out[:n], eps_next, act_dim, log_std_min, log_std_max)
    x = np.empty((n, obs_dim + act_dim), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = nobs, next_a
    q_next = np.minimum(member_forward(x, TW, Tb, 0)[2], member_forward(x, TW, Tb, 1)[2])
    target = np.empty(n, np.float32)
    for i in range(n):
        target[i] = reward_scale * rew[i] + (1.0 - terminal[i]) * gamma * (q_next[i] - alpha * next_logp[i])
    x[:, :obs_dim], x[:, obs_dim:] = obs, act
    return _critic_grad(x, target, W, b, gW, gb)


@nb.njit(**JIT)
def actor_grad(A, gA, W, b, alpha, obs, eps, scratch, log_std_min, log_std_max):
    """The actor's loss mean(alpha log pi(a|s) - min Q(s, a)), a ~ pi(s), and its gradient into ``gA``, the
    critics fixed (``SAC.update``'s second half); returns (loss, log pi)."""
    n, obs_dim = obs.shape
    act_dim = eps.shape[1]
    h1, h2 = scratch[0], scratch[1]
    a, u, std, tanh_raw, logp = _squashed(scratch[2], eps, act_dim, log_std_min, log_std_max)
    x = np.empty((n, obs_dim + act_dim), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = obs, a
    da, q_pi = grad_action(x, W, b, obs_dim, False)
    dout = np.empty((n, 2 * act_dim), np.float32)
    actor_loss = 0.0
    for i in range(n):
        actor_loss += (alpha * logp[i] - q_pi[i]) / n
        for j in range(act_dim):
            # d/du of the loss: through a = tanh(u), and alpha/n times that of the tanh correction in log pi
            du = da[i, j] * (1.0 - a[i, j] * a[i, j]) + alpha / n * (2.0 - 4.0 / (1.0 + math.exp(2.0 * u[i, j])))
            d_log_std = -alpha / n + du * std[i, j] * eps[i, j]
            dout[i, j] = du
            dout[i, act_dim + j] = d_log_std * 0.5 * (log_std_max - log_std_min) * (1.0 - tanh_raw[i, j] ** 2)
    mlp_backward(A, gA, obs, h1, h2, dout)
    return actor_loss, logp


# -- Q_risk and pi_rec (``safety_explicit``) ------------------------------------------------------


@nb.njit(**JIT)
def max_risk(x, W, b):
    """max_k sigmoid(Q_k) of the twin members at rows x (B,), no gradient."""
    return np.maximum(sigmoid(member_forward(x, W, b, 0)[2]), sigmoid(member_forward(x, W, b, 1)[2]))


@nb.njit(**JIT)
def risk_grad(x, target, W, b, gW, gb, bce):
    """Q_risk's loss to ``target``, the sum over members of the mean over rows of (sigmoid(l) - target)^2,
    or with ``bce`` of the cross-entropy of the logits l against it, and its gradient into ``gW``/``gb``;
    also the mean over rows of max_k sigmoid(l_k)."""
    n = x.shape[0]
    loss = 0.0
    risk = np.zeros(n, np.float32)
    for k in range(W[0].shape[0]):
        z1, z2, logit = member_forward(x, W, b, k)
        q = sigmoid(logit)
        dq = np.empty((n, 1), np.float32)
        s = 0.0
        for i in range(n):
            t, li, qi = target[i], logit[i], q[i]
            if bce:  # torch's stable form: max(l, 0) - l t + log(1 + exp(-|l|)); its gradient (sigmoid(l) - t)
                s += max(li, 0.0) - li * t + math.log1p(math.exp(-abs(li)))
                dq[i, 0] = (qi - t) / n
            else:  # through the sigmoid: its backward is g (1 - y) y
                e = qi - t
                s += e * e
                dq[i, 0] = np.float32(2.0 * e / n) * (np.float32(1.0) - qi) * qi
            risk[i] = max(risk[i], qi)
        loss += s / n
        member_backward(x, z1, z2, dq, W, gW, gb, k)
    return loss, risk.mean()


@nb.njit(**JIT)
def recovery_grad(R, gR, W, b, obs):
    """pi_rec's loss, the mean over rows of max_k sigmoid(Q_k(s, pi_rec(s))) with Q_risk held fixed, and
    its gradient into ``gR``; ``R`` the actor's (weight, bias) x 3, its output tanh(f(s))."""
    n, obs_dim = obs.shape
    h1, h2, out = mlp_forward(R, obs)
    a = np.tanh(out)
    x = np.empty((n, obs_dim + a.shape[1]), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = obs, a
    da, risk = grad_action(x, W, b, obs_dim, True)
    mlp_backward(R, gR, obs, h1, h2, da * (np.float32(1.0) - a * a))
    return risk.mean()
