"""The jobs of a study and where they run: a spawn process pool on this machine, or Ray tasks.

A job is one seed of one (setting, method), or the model test of a (setting, method). ``run_job`` is
the same function on either backend and is deterministic given the job (its seed fixes every RNG), so
a study gives the same numbers on a laptop and on a cluster.

A job stopped by SIGINT raises ``Interrupted``; a training job keeps its last checkpoint (written every
``checkpoint_every`` episodes), from which the study's rerun resumes it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import socket
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bresa_agent import worker_sigint
from bresa_agent.config import ConfigError, RunConfig
from bresa_agent.extras import require
from bresa_agent.worker_sigint import Interrupted  # noqa: F401 (the study's and ``bresa train``'s name for it)

INTERRUPT_GRACE_S = 2.0
"""After Ctrl-C, how long running jobs (or ``bresa train``'s seeds) have to stop on their own (a terminal's
Ctrl-C reaches the pool's workers too) before the command interrupts them itself."""

INTERRUPT_AGAIN_S = 10.0
"""A job still running this long after the command interrupted it is interrupted again: a SIGINT stops a
job at its next safe point, between two decisions (``worker_sigint``), so the interrupt was lost on the way
(a Ray task's process that had not yet installed the handler)."""


class Reinterrupt:
    """After Ctrl-C, when a command interrupts its running jobs itself: ``INTERRUPT_GRACE_S`` after the
    Ctrl-C, then every ``INTERRUPT_AGAIN_S`` while any still runs."""

    def __init__(self):
        self.times = 0
        self._last: float | None = None

    def due(self, ctrl_c_at: float) -> bool:
        """True when the interrupt is due now (and counts it as sent)."""
        since, wait_s = (ctrl_c_at, INTERRUPT_GRACE_S) if self._last is None else (self._last, INTERRUPT_AGAIN_S)
        if time.monotonic() - since <= wait_s:
            return False
        self._last, self.times = time.monotonic(), self.times + 1
        return True


class CtrlC:
    """SIGINT while a command waits on its workers: the first sets ``at`` (the command then winds down at
    a point of its choosing, never inside a call to the workers or the progress queue), a second raises
    KeyboardInterrupt. Installed only from the main thread (Python delivers signals there)."""

    def __init__(self):
        self.at: float | None = None
        self._previous = None

    def install(self) -> None:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame):
        if self.at is not None:
            raise KeyboardInterrupt
        self.at = time.monotonic()

    def restore(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


def terminate_children() -> None:
    """SIGTERM to this process's multiprocessing children, for a second Ctrl-C: the command stops waiting.
    Checkpoints are written atomically, so a job stopped mid-write resumes from its previous one."""
    for child in mp.active_children():
        child.terminate()


def interrupt_children() -> None:
    """SIGINT to this process's multiprocessing children: a process pool's workers."""
    for child in mp.active_children():
        try:
            os.kill(child.pid, signal.SIGINT)
        except (ProcessLookupError, TypeError):  # gone, or not started
            pass


def stop_children(grace_s: float = INTERRUPT_GRACE_S) -> None:
    """For workers whose jobs keep nothing (the model test's episodes, whose rows the command writes):
    SIGINT, then SIGTERM to those still there after ``grace_s``: a worker that a Ctrl-C found importing
    its modules takes it only once they are loaded (``worker_sigint.spawn_context``)."""
    interrupt_children()
    deadline = time.monotonic() + grace_s
    while mp.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    terminate_children()


@dataclass(frozen=True)
class Job:
    kind: str
    """"train" (one seed) or "evaluate" (the model test of the group's best seed)."""
    setting: str
    method: str
    seed: int
    run: RunConfig
    group_dir: str
    """``DIR/<setting>/<method>``: the run directory that ``bresa train`` would write."""
    offline_dir: str | None = None
    episodes: int = 0
    """Model test episodes (kind "evaluate")."""
    test_seed: int = 10_000
    env_overrides: tuple[str, ...] = ()
    """A model test in a changed env (``bresa evaluate --set``: the perturbation test's ``env.push_force=F``)."""

    @property
    def key(self) -> str:
        if self.kind == "train":
            return f"{self.setting}/{self.method}/seed_{self.seed}"
        tags = "".join(
            f"_{k.strip().rsplit('.', 1)[-1]}{v.strip()}" for k, _, v in (o.partition("=") for o in self.env_overrides)
        )
        return f"{self.setting}/{self.method}/model_test{tags}"


def run_job(job: Job) -> dict[str, Any]:
    """Run one job in this process; returns its result (a summary row, or the model test) and its wall time."""
    from bresa_agent.runtime import single_thread_cpu

    started = time.perf_counter()
    with worker_sigint.job(job.key):
        single_thread_cpu()
        if job.kind == "train":
            from bresa_agent.training.seed_run import train_seed

            result = train_seed(
                job.run,
                job.seed,
                Path(job.group_dir) / f"seed_{job.seed}",
                resume=True,
                offline_dir=Path(job.offline_dir) if job.offline_dir else None,
            )
        elif job.kind == "evaluate":
            from bresa_agent.training.model_test import evaluate

            result = evaluate(
                Path(job.group_dir),
                job.episodes,
                None,
                job.test_seed,
                resume="or_restart",
                env_overrides=job.env_overrides,
            )
        else:
            raise ValueError(f"unknown job kind {job.kind!r}")
    return {"result": result, "job_wall_s": round(time.perf_counter() - started, 2), "host": socket.gethostname()}


def run_ray_job(job: Job) -> dict[str, Any]:
    """``run_job`` as a Ray task: ``ray.cancel`` simulates a SIGINT in the task's process."""
    worker_sigint.install(forget=True)
    return run_job(job)


class PoolBackend:
    """Jobs on a spawn process pool of ``workers`` processes (each single-threaded)."""

    name = "process pool"

    def __init__(self, workers: int):
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def _ensure(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=worker_sigint.spawn_context(), initializer=worker_sigint.install
            )
        return self._pool

    def submit(self, job: Job):
        pool = self._ensure()
        try:
            handle = pool.submit(run_job, job)
        except BrokenProcessPool:  # it broke since the last wait: its jobs end so; a fresh pool takes this one
            self.close()
            pool = self._ensure()
            handle = pool.submit(run_job, job)
        handle.pool = pool  # (which pool: one broken is closed once, not a fresh one after it)
        return handle

    def wait(self, handles: list, timeout: float) -> list:
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def interrupt(self, handles: list) -> None:
        """Stop the running jobs: SIGINT to the pool's workers."""
        interrupt_children()

    def result(self, handle) -> dict[str, Any]:
        try:
            return handle.result()
        except BrokenProcessPool:
            if handle.pool is self._pool:  # a worker died (e.g. out of memory): the next submit starts a fresh pool
                self.close()
            raise

    def close(self, wait: bool = True) -> None:
        """Shut the pool down; ``wait=False`` (a second Ctrl-C) terminates the running jobs first."""
        if self._pool is not None:
            if not wait:
                terminate_children()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
"""An HTTP/2 client's connection preface and an empty SETTINGS frame (RFC 9113, 3.4 and 6.5)."""


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """``host:port`` (or ``ray://host:port``) answers as a gRPC server does, so that a wrong address fails
    in seconds: a Ray GCS and a Ray Client server speak gRPC, whose HTTP/2 server sends a SETTINGS frame
    first. ``ray.init`` on a port that accepts but is something else waits for ever. With ``RAY_USE_TLS``
    (Ray's TLS, whose handshake comes first) only the connect is checked."""
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise ConfigError(f"--ray {address!r}: expected auto, local, host:port or ray://host:port")
    try:
        connection = socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout)
    except OSError as exc:
        raise ConfigError(f"--ray {address}: cannot reach {host}:{port} ({exc})") from exc
    if os.environ.get("RAY_USE_TLS", "0").strip().lower() in ("1", "true"):
        connection.close()
        return
    with connection:
        head, deadline = b"", time.monotonic() + timeout
        try:
            connection.sendall(_HTTP2_PREFACE)
            while len(head) < 9:
                connection.settimeout(max(deadline - time.monotonic(), 1e-3))  # one limit for all the reads
                chunk = connection.recv(9 - len(head))
                if not chunk:
                    break
                head += chunk
        except TimeoutError:  # it accepts and says nothing (or too little)
            raise ConfigError(
                f"--ray {address}: {host}:{port} accepts but does not answer as Ray does (gRPC) within {timeout:g} s"
            ) from None
        except OSError as exc:
            raise ConfigError(
                f"--ray {address}: {host}:{port} accepts, then fails as no Ray server does ({exc})"
            ) from exc
    if len(head) < 9 or head[3] != 0x04:  # an HTTP/2 frame header whose type is SETTINGS
        raise ConfigError(
            f"--ray {address}: {host}:{port} answers, but not as a Ray GCS or Ray Client server does "
            f"(gRPC); it sent {head!r}"
        )


class RayBackend:
    """Jobs as Ray tasks (one CPU each) on ``address``: ``local`` starts a Ray instance in this process
    (``workers`` CPUs), ``auto`` joins the cluster this machine belongs to, ``host:port`` / ``ray://...``
    a given one. An already initialized Ray (``ray.init`` called by the caller) is used as it is. On a
    cluster, the study directory must be on a filesystem every node mounts at the same path.

    ``local`` keeps Ray's own choice of address: its GCS and raylet listen on the machine's interface
    address (the one ``ray.util.get_node_ip_address()`` finds), not on 127.0.0.1, even with
    ``_node_ip_address="127.0.0.1"``. To keep a local Ray on loopback, run the command in a network
    namespace of its own, where ``lo`` is the only interface (root, or a user namespace)::

        unshare -n sh -c 'ip link set lo up && exec bresa study CONFIG --out DIR --ray local'

    (the tests run every local Ray so: ``test/ray_test_helpers.py``)."""

    name = "ray"

    def __init__(self, address: str, workers: int | None):
        import logging

        ray = require("ray", "--ray")

        self.ray = ray
        if address not in ("local", "auto"):  # (also when Ray is up already: the address given must be one)
            _check_reachable(address)
        self._owned = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
            }
            try:
                if address == "local":
                    ray.init(num_cpus=workers or os.cpu_count() or 1, **kwargs)
                else:
                    ray.init(address=address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ConfigError(f"--ray {address}: {exc}") from exc
            self._owned = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = max(1, min(workers, cpus) if workers else cpus)
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_ray_job)
        self._submitted: list = []

    def submit(self, job: Job):
        handle = self._task.remote(job)
        self._submitted.append(handle)
        return handle

    def wait(self, handles: list, timeout: float) -> list:
        ready, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        rest = [h for h in handles if h not in ready]
        if ready and rest:  # collect every other finished task as well
            more, _ = self.ray.wait(rest, num_returns=len(rest), timeout=0)
            ready += more
        return ready

    def interrupt(self, handles: list) -> None:
        """Stop the running jobs: Ray simulates a SIGINT in each task's process (``worker_sigint``)."""
        for handle in handles:
            self.ray.cancel(handle)

    def result(self, handle) -> dict[str, Any]:
        try:
            return self.ray.get(handle)
        except self.ray.exceptions.TaskCancelledError:
            raise Interrupted("cancelled") from None
        except self.ray.exceptions.RayTaskError as exc:  # re-raise the job's own exception
            cause = exc.as_instanceof_cause()
            raise cause from None

    def close(self, wait: bool = True) -> None:
        """Disconnect, and stop the local Ray instance this backend started (its tasks with it). With
        ``wait=False`` (a second Ctrl-C) tasks on a cluster are cancelled by force first."""
        if not wait:
            for handle in self._submitted:
                self.ray.cancel(handle, force=True)
        if self._owned:
            self.ray.shutdown()
