"""Timers of the maze's 1 kHz control tick on the training path itself (``bresa bench control``).

``TickTimer`` times every tick and the ``mj_step`` inside it: ``tick_over_step``, the ratio the control
tick's speed target is set in (docs/graph_benchmarks.md). ``NativeTimer`` times each compiled call of a
tick (MuJoCo's step, Pinocchio's five calls, the numba kernels of the critic, the impedance law, the state
and the F/T reading), each with its dispatch from Python, and sums them per tick: ``native_over_step`` is
about the ratio a tick would have with no Python between those calls, the floor of ``tick_over_step`` for
today's compiled work. Both patch the call sites for their window and restore them after; the native
timers' own calls make each tick slower, so its window is another one, of other ticks.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any, Callable, Iterator

import numpy as np

import bresa_core.ensemble_mlp
import bresa_core.impedance
import bresa_sim.maze.physics

pin = bresa_core.impedance.pin
"""Pinocchio, as the impedance law calls it (its functions are looked up there at every call)."""

PINOCCHIO_CALLS = ("computeJointJacobians", "updateFramePlacement", "getFrameJacobian", "crba", "nonLinearEffects")
"""The Pinocchio functions of ``CartesianImpedance.forward``, once per tick."""

KERNELS = (
    (bresa_core.ensemble_mlp, "_forward"),  # Q_risk of the reflex (``EnsembleMLP``)
    (bresa_core.impedance, "forward_tick"),  # the state and J M^-1 (``CartesianImpedance.forward``)
    (bresa_core.impedance, "trajectory_torque"),  # the impedance law (``CartesianImpedance.trajectory_torque``)
    (bresa_sim.maze.physics, "_after_step"),  # the checks and the F/T reading after ``mj_step``
)
"""The compiled (numba) calls of a tick, as (module, the name its callers look up there)."""


def percentiles_us(samples: list[float]) -> tuple[float, float]:
    """p50 and p99 of ``samples`` (s), in microseconds."""
    us = np.asarray(samples) * 1e6
    return float(np.percentile(us, 50)), float(np.percentile(us, 99))


class TickTimer:
    """Times every control tick of a ``MazeEnv`` and the ``mj_step`` call inside it: the env's
    ``physics.mj_step`` is wrapped and the control loop's observer (called once per executed minor
    action) stamps the end of each tick. A tick is the time between two stamps of one action (the first
    tick of an action also holds the decision's work and is left out); its samples include the two
    timers' own calls, so the ratio errs high."""

    def __init__(self, env) -> None:
        self.ticks: list[float] = []
        """Whole ticks (s): the minor action, the reflex's Q_risk, the impedance law, the step, the state."""
        self.steps: list[float] = []
        """The ``mj_step`` call of every tick (s)."""
        self._last: float | None = None
        self._env, self._step, self._observer = env, env.physics.mj_step, env.control_loop.observer
        env.physics.mj_step, env.control_loop.observer = self._timed_step, self._stamp

    def _timed_step(self, model, data) -> None:
        t0 = time.perf_counter()
        self._step(model, data)
        self.steps.append(time.perf_counter() - t0)

    def _stamp(self, state, minor_action, risk) -> None:
        now = time.perf_counter()
        if self._last is not None:
            self.ticks.append(now - self._last)
        self._last = now

    def new_action(self) -> None:
        """The next tick starts a decision: no tick is measured up to it."""
        self._last = None

    def stop(self) -> dict[str, Any]:
        """Restore the env; the ticks' and the steps' p50 and p99 (us), and ``tick_over_step``: the tick's
        p50 over the step's (the share of a tick that is not MuJoCo's, whatever the machine's speed)."""
        self._env.physics.mj_step, self._env.control_loop.observer = self._step, self._observer
        tick50, tick99 = percentiles_us(self.ticks)
        step50, step99 = percentiles_us(self.steps)
        return {
            "tick_us_p50": tick50,
            "tick_us_p99": tick99,
            "mj_step_us_p50": step50,
            "mj_step_us_p99": step99,
            "tick_over_step": tick50 / step50,
            "timed_ticks": len(self.ticks),
            "timed_steps": len(self.steps),
        }


class NativeTimer:
    """Sums the time of a tick's compiled calls (``KERNELS``, ``PINOCCHIO_CALLS`` and ``mj_step``), per
    tick, while ``patched()`` is open; the ticks are those of the env's control loop (its observer)."""

    def __init__(self, env) -> None:
        self.native: list[float] = []
        """The compiled calls of every tick (s), ``mj_step`` included."""
        self.steps: list[float] = []
        """``mj_step`` alone, of the same ticks (s)."""
        self.calls: dict[str, int] = {}
        """How often each timed function ran in the window (``KERNELS``' names, ``PINOCCHIO_CALLS``, ``mj_step``)."""
        self._env, self._sum, self._step_time, self._open = env, 0.0, 0.0, False

    def _timed(self, name: str, fn: Callable, is_step: bool = False) -> Callable:
        clock, calls = time.perf_counter, self.calls
        calls[name] = 0

        def timed(*args, **kwargs):
            t0 = clock()
            result = fn(*args, **kwargs)
            dt = clock() - t0
            self._sum += dt
            calls[name] += 1
            if is_step:
                self._step_time = dt
            return result

        return timed

    def _stamp(self, state, minor_action, risk) -> None:
        if self._open:  # (the first tick of an action also holds the decision's calls)
            self.native.append(self._sum)
            self.steps.append(self._step_time)
        self._sum, self._open = 0.0, True

    def new_action(self) -> None:
        """The next tick starts a decision: it is not counted."""
        self._open = False

    @contextlib.contextmanager
    def patched(self) -> Iterator["NativeTimer"]:
        """The call sites wrapped by timers, restored on exit."""
        env = self._env
        saved = [(module, name, getattr(module, name)) for module, name in KERNELS]
        saved += [(pin, name, getattr(pin, name)) for name in PINOCCHIO_CALLS]
        step, observer = env.physics.mj_step, env.control_loop.observer
        try:
            for module, name, fn in saved:
                setattr(module, name, self._timed(name, fn))
            env.physics.mj_step, env.control_loop.observer = self._timed("mj_step", step, is_step=True), self._stamp
            yield self
        finally:
            for module, name, fn in saved:
                setattr(module, name, fn)
            env.physics.mj_step, env.control_loop.observer = step, observer

    def result(self) -> dict[str, Any]:
        """The native time per tick (p50 us), its ``mj_step`` (p50 us), ``native_over_step`` and the calls of
        each timed function (``native_calls``)."""
        native50, _ = percentiles_us(self.native)
        step50, _ = percentiles_us(self.steps)
        return {
            "native_us_p50": native50,
            "native_mj_step_us_p50": step50,
            "native_over_step": native50 / step50,
            "native_timed_ticks": len(self.native),
            "native_calls": dict(self.calls),
        }
