"""SAC's update with its gradients written out, in two compiled calls (``agent.sac_update: explicit``).

The same update as ``SAC.update`` under autograd, in the same order and on the same tensors: the
gradients of the same losses go into the parameters' ``.grad``, torch's Adam step runs on the same
optimizers' state (compiled here: ``adam_step``), and the same two draws of ``torch.randn`` give the
actions' noise. So checkpoints, ``act`` and the other implementation see every step, and the two differ
by float rounding only (``test_sac_explicit`` bounds it: 2e-7 on the parameters after each step from
the same state, 2e-6 after the first). What is faster: no autograd graph, the element-wise
passes fused into loops, and the actor's two forwards (on s' for the target, on s for its loss, both
before its step) run as one product of 2B rows; and the actor loss's backward through min(Q1, Q2) runs
each critic member on the rows where it is the minimum only, where autograd multiplies the other rows'
zeros too: 15 products of B x 256 x 256 where autograd has 16; and the Adam steps run in one
vectorized loop each, without torch's dispatch. The products run in the BLAS that numba
calls (scipy's OpenBLAS), at torch's rate here. Two hidden layers (the paper's 256-256); other shapes
take ``sac_update: autograd``. ``docs/training_speed.md`` has the measurements.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import torch

from bresa_agent.networks import LOG_STD_MAX, LOG_STD_MIN

JIT = dict(cache=True, nogil=True, boundscheck=False)
HALF_LOG_2PI, LOG2 = 0.5 * math.log(2.0 * math.pi), math.log(2.0)


@nb.njit(**JIT)
def _bias_relu(z, b):
    """z <- relu(z + b), b broadcast over rows."""
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            v = z[i, j] + b[j]
            z[i, j] = v if v > 0.0 else np.float32(0.0)


@nb.njit(**JIT)
def _mask_colsum(d, h, gb):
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
def _q(x, weights, biases, k):
    """Critic member k at rows x: (first hidden, second hidden, Q (B,)); weights (n, in, out)."""
    z1 = np.dot(x, weights[0][k])
    _bias_relu(z1, biases[0][k, 0])
    z2 = np.dot(z1, weights[1][k])
    _bias_relu(z2, biases[1][k, 0])
    return z1, z2, np.dot(z2, weights[2][k])[:, 0] + biases[2][k, 0, 0]


@nb.njit(**JIT)
def _squashed(out, eps, act_dim):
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
            log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (tj + 1.0)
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
        z1, z2, q = _q(x, W, b, k)
        dq = np.empty((n, 1), np.float32)
        s = 0.0
        for i in range(n):
            e = q[i] - target[i]
            s += e * e
            dq[i, 0] = 2.0 * e / n
        loss += s / n
        gW[2][k] = np.dot(z2.T, dq)
        gb[2][k, 0, 0] = dq.sum()
        dz2 = np.empty_like(z2)
        _outer_mask_colsum(dq[:, 0], W[2][k][:, 0], z2, dz2, gb[1][k, 0])
        gW[1][k] = np.dot(z1.T, dz2)
        dz1 = np.dot(dz2, W[1][k].T)
        _mask_colsum(dz1, z1, gb[0][k, 0])
        gW[0][k] = np.dot(x.T, dz1)
    return loss


@nb.njit(**JIT)
def _grad_action_of_min_q(x, W, b, obs_dim):
    """d/da of mean over rows of -min_k Q_k(s, a) at rows x = [s, a], the critics held fixed; each member
    back-propagates only the rows where it is the minimum (the others' gradient is zero). Also returns
    min_k Q_k."""
    n = x.shape[0]
    z1a, z2a, qa = _q(x, W, b, 0)
    z1b, z2b, qb = _q(x, W, b, 1)
    da = np.zeros((n, x.shape[1] - obs_dim), np.float32)
    rows = np.empty(n, np.int64)
    for k in range(2):
        z1, z2 = (z1a, z2a) if k == 0 else (z1b, z2b)
        m = 0
        for i in range(n):
            if (qa[i] <= qb[i]) == (k == 0):  # torch's min takes the first member on a tie
                rows[m] = i
                m += 1
        if m == 0:
            continue
        hidden = z2.shape[1]
        dz2, z1r = np.empty((m, hidden), np.float32), np.empty((m, z1.shape[1]), np.float32)
        for r in range(m):
            i = rows[r]
            for j in range(hidden):
                dz2[r, j] = np.float32(-1.0 / n) * W[2][k, j, 0] if z2[i, j] > 0.0 else np.float32(0.0)
            z1r[r] = z1[i]
        dz1 = np.dot(dz2, W[1][k].T)
        for r in range(m):
            for j in range(dz1.shape[1]):
                if z1r[r, j] <= 0.0:
                    dz1[r, j] = 0.0
        dx = np.dot(dz1, W[0][k][obs_dim:].T)
        for r in range(m):
            da[rows[r]] += dx[r]
    return da, np.minimum(qa, qb)


@nb.njit(**JIT)
def critic_grad(A, W, b, gW, gb, TW, Tb, alpha, obs, act, rew, nobs, terminal, eps_next, eps, gamma,
                reward_scale, scratch):
    """The critics' loss to the soft Bellman target and its gradient (``SAC.update``'s first half). ``A``
    the actor's (weight (out, in), bias) x 3 as nn.Linear holds them, ``W``/``b`` the twin critics'
    (n, in, out)/(n, 1, out) per layer, ``TW``/``Tb`` their targets. The actor's forward at s and s' runs
    here as one product; ``scratch`` keeps its s rows for ``actor_grad``: (h1, h2, head)."""
    n, obs_dim = obs.shape
    act_dim = act.shape[1]
    s2 = np.empty((2 * n, obs_dim), np.float32)  # the actor, not yet stepped, at s' and s at once
    s2[:n], s2[n:] = nobs, obs
    h1 = np.dot(s2, A[0].T)
    _bias_relu(h1, A[1])
    h2 = np.dot(h1, A[2].T)
    _bias_relu(h2, A[3])
    out = np.dot(h2, A[4].T) + A[5]
    scratch[0][:] = h1[n:]
    scratch[1][:] = h2[n:]
    scratch[2][:] = out[n:]
    next_a, _, _, _, next_logp = _squashed(out[:n], eps_next, act_dim)
    x = np.empty((n, obs_dim + act_dim), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = nobs, next_a
    q_next = np.minimum(_q(x, TW, Tb, 0)[2], _q(x, TW, Tb, 1)[2])
    target = np.empty(n, np.float32)
    for i in range(n):
        target[i] = reward_scale * rew[i] + (1.0 - terminal[i]) * gamma * (q_next[i] - alpha * next_logp[i])
    x[:, :obs_dim], x[:, obs_dim:] = obs, act
    return _critic_grad(x, target, W, b, gW, gb)


@nb.njit(**JIT)
def actor_grad(A, gA, W, b, alpha, obs, eps, scratch):
    """The actor's loss mean(alpha log pi(a|s) - min Q(s, a)), a ~ pi(s), and its gradient into ``gA``, the
    critics fixed (``SAC.update``'s second half); returns (loss, log pi)."""
    n, obs_dim = obs.shape
    act_dim = eps.shape[1]
    h1, h2 = scratch[0], scratch[1]
    a, u, std, tanh_raw, logp = _squashed(scratch[2], eps, act_dim)
    x = np.empty((n, obs_dim + act_dim), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = obs, a
    da, q_pi = _grad_action_of_min_q(x, W, b, obs_dim)
    dout = np.empty((n, 2 * act_dim), np.float32)
    actor_loss = 0.0
    for i in range(n):
        actor_loss += (alpha * logp[i] - q_pi[i]) / n
        for j in range(act_dim):
            # d/du of the loss: through a = tanh(u), and alpha/n times that of the tanh correction in log pi
            du = da[i, j] * (1.0 - a[i, j] * a[i, j]) + alpha / n * (2.0 - 4.0 / (1.0 + math.exp(2.0 * u[i, j])))
            d_log_std = -alpha / n + du * std[i, j] * eps[i, j]
            dout[i, j] = du
            dout[i, act_dim + j] = d_log_std * 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (1.0 - tanh_raw[i, j] ** 2)
    gA[4][:] = np.dot(dout.T, h2)
    gA[5][:] = dout.sum(axis=0)
    dh2 = np.dot(dout, A[4])
    _mask_colsum(dh2, h2, gA[3])
    gA[2][:] = np.dot(dh2.T, h1)
    dh1 = np.dot(dh2, A[2])
    _mask_colsum(dh1, h1, gA[1])
    gA[0][:] = np.dot(dh1.T, obs)
    return actor_loss, logp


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


class _Adam:
    """A torch Adam optimizer stepped by ``adam_step`` on numpy views of its tensors (its ``step()`` costs
    2-3x as long here, in its kernel and in Python), so that its ``state_dict`` is torch's own: a
    checkpoint resumes under either update. ``grads``: views to step from, where not the ``.grad``."""

    def __init__(self, opt: torch.optim.Adam, grads: tuple[np.ndarray, ...] | None = None):
        group, = opt.param_groups
        if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
            raise ValueError("the explicit SAC update steps plain Adam only (no weight decay, amsgrad or maximize)")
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


class ExplicitUpdate:
    """``SAC.update`` for a ``SAC`` with two hidden layers, on numpy views of its tensors."""

    def __init__(self, sac):
        actor = [m for m in (*sac.actor.trunk, sac.actor.head) if isinstance(m, torch.nn.Linear)]
        if len(actor) != 3:
            raise ValueError(f"the explicit SAC update needs two hidden layers, got {len(actor) - 1}")
        self.sac = sac
        self.actor = [t for m in actor for t in (m.weight, m.bias)]
        self.critic = [p for layer in sac.critic.layers for p in (layer.weight, layer.bias)]
        self.targets = [p for layer in sac.critic_target.layers for p in (layer.weight, layer.bias)]
        self.alpha_grad = np.zeros(1, np.float32)
        self.scratch: tuple[np.ndarray, ...] = ()
        self._pointers: tuple[int, ...] = ()  # bound at the first update, when the optimizers' state is made

    def _optimizers(self) -> list[_Adam]:
        sac = self.sac
        return [_Adam(sac.critic_opt), _Adam(sac.actor_opt),
                *([_Adam(sac.alpha_opt, (self.alpha_grad,))] if sac.alpha_opt is not None else [])]

    def _bind(self) -> None:
        """The numpy views (no copies) of the parameters, their ``.grad`` (made here where missing), the
        target critics and the optimizers' state: made again where a tensor has moved (a copied SAC, a
        ``.grad`` set to None, a loaded ``state_dict``)."""
        for p in (*self.actor, *self.critic):
            if p.grad is None:
                p.grad = torch.zeros_like(p)
        view = lambda ps: tuple(p.detach().numpy() for p in ps)  # noqa: E731
        self.A, self.gA = view(self.actor), tuple(p.grad.numpy() for p in self.actor)
        self.W, self.b = view(self.critic[0::2]), view(self.critic[1::2])
        self.gW, self.gb = tuple(p.grad.numpy() for p in self.critic[0::2]), tuple(p.grad.numpy() for p in self.critic[1::2])
        self.TW, self.Tb = view(self.targets[0::2]), view(self.targets[1::2])
        self.opts = self._optimizers()
        for opt in self.opts:
            opt.bind()
        self._pointers = self._where()

    def _where(self) -> tuple[int, ...]:
        sac = self.sac
        states = [s for o in (sac.critic_opt, sac.actor_opt, sac.alpha_opt) if o is not None
                  for s in (id(o.state), *(t.data_ptr() for st in o.state.values() for t in st.values()))]
        return (*(t.data_ptr() for t in (*self.actor, *self.critic, *self.targets, sac.log_alpha)),
                *(-1 if p.grad is None else p.grad.data_ptr() for p in (*self.actor, *self.critic)), *states)

    def __call__(self, batch) -> dict[str, float]:
        sac = self.sac
        if self._where() != self._pointers:
            self._bind()
        n, act_dim = batch.action.shape
        if not self.scratch or self.scratch[0].shape[0] != n:
            self.scratch = (np.empty((n, self.A[0].shape[0]), np.float32),  # the actor's layers at s
                            np.empty((n, self.A[2].shape[0]), np.float32), np.empty((n, 2 * act_dim), np.float32))
        eps_next, eps = torch.randn(n, act_dim).numpy(), torch.randn(n, act_dim).numpy()  # autograd's two draws
        terminal = torch.maximum(batch.done, batch.cost) if sac.terminal_on_violation else batch.done
        f32 = lambda x: np.ascontiguousarray(x.numpy(), np.float32)  # noqa: E731 (no copy where it is one)
        obs, alpha = f32(batch.obs), float(sac.log_alpha.detach().exp())
        critic_loss = critic_grad(self.A, self.W, self.b, self.gW, self.gb, self.TW, self.Tb, alpha, obs,
                                  f32(batch.action), f32(batch.reward), f32(batch.next_obs), f32(terminal),
                                  eps_next, eps, sac.gamma, sac.reward_scale, self.scratch)
        self.opts[0].step()
        actor_loss, logp = actor_grad(self.A, self.gA, self.W, self.b, alpha, obs, eps, self.scratch)
        self.opts[1].step()
        out = {"sac/critic_loss": float(critic_loss), "sac/actor_loss": float(actor_loss), "sac/alpha": alpha}
        if sac.alpha_opt is not None:
            mean_logp = float(logp.mean())
            self.alpha_grad[0] = -(mean_logp + sac.target_entropy)  # d/d log_alpha of -log_alpha (log pi + H)
            self.opts[2].step()
            out["sac/entropy"] = -mean_logp
        polyak(self.TW, self.Tb, self.W, self.b, sac.tau)
        return out
