"""The controller's critic, hot-swapped while the agent trains (``/bresa/critic``), without ROS.

A load takes tens of ms, too long for a 1 kHz tick: updates load in order on their own thread, and the
swap is one reference assignment, so the tick after it uses the new critic. A version not newer than the
current one is skipped; a file that fails to load keeps the previous critic. ``loading`` is true from an
update's arrival until the queue is empty (a Bresa controller without a critic lets an action wait for
the first one meanwhile, rather than reject it).
"""

from __future__ import annotations

import queue
import threading
from typing import Callable

from bresa_controller.critic import CriticLoadError, TorchScriptCritic


def node_log(logger) -> Callable[[str, str], None]:
    """``log(level, message)`` onto an rclpy logger, a call site per severity (rclpy refuses a call site
    whose severity changes: a failed load logged at "error" made every later "info" raise)."""

    def log(level: str, message: str) -> None:
        if level == "error":
            logger.error(message)
        else:
            logger.info(message)

    return log


class CriticUpdates:
    def __init__(self, critic: TorchScriptCritic | None, log: Callable[[str, str], None]) -> None:
        """``critic``: the one loaded at start-up, if any; ``log(level, message)``, level "info" or "error"."""
        self.critic = critic
        self.loading = False
        self._log = log
        self._queue: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        self._waiting = 0
        self._idle = threading.Event()
        self._idle.set()
        threading.Thread(target=self._load, daemon=True, name="critic-updates").start()

    def put(self, path: str, version: int) -> None:
        """The agent's newest critic file and its version (from any thread)."""
        with self._lock:
            self._waiting += 1
            self.loading = True
            self._idle.clear()
        self._queue.put((path, version))

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Until every update so far is loaded or refused (True), or ``timeout`` (False)."""
        return self._idle.wait(timeout)

    def _load(self) -> None:
        while True:
            path, version = self._queue.get()
            try:
                self._take(path, version)
            except Exception as exc:  # any failure keeps the previous critic and this thread alive
                try:
                    self._log(
                        "error",
                        f"critic version {version} from {path}: {type(exc).__name__}: {exc}; "
                        "keeping the previous critic",
                    )
                except Exception:  # the log itself (rclpy shutting down): nothing left to tell
                    pass
            finally:
                with self._lock:
                    self._waiting -= 1
                    if self._waiting == 0:
                        self.loading = False
                        self._idle.set()

    def _take(self, path: str, version: int) -> None:
        current = self.critic
        if current is not None and version <= current.version:
            self._log("info", f"critic version {version} skipped: version {current.version} is newer")
            return
        try:
            critic = TorchScriptCritic(path)
        except CriticLoadError as exc:
            self._log("error", f"{exc}; keeping the previous critic")
            return
        self.critic = critic  # one reference swap: the next tick uses it
        self._log("info", f"critic version {version} loaded from {path} ({critic.evaluator} evaluator)")
