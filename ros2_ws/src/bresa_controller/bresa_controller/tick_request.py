"""A homing or a tare that the controller's ticks run for a service call, without ROS.

``/bresa_controller/home`` and ``/bresa_controller/tare`` are answered on the executor's thread, while the
1 kHz ticks run on another: the call is handed over as a ``TickRequest``, each tick runs ``step`` (a
homing, ``bresa_controller.homing``, then with ``tare_after`` a tare at the start; or a tare alone,
``bresa_controller.ft_tare``) and commands the torque it returns, and the service answers once
``answer`` has been called with the outcome.
"""

from __future__ import annotations

import threading

import numpy as np

from bresa_controller.ft_tare import WrenchTare
from bresa_controller.homing import Homing, HomingConfig, HomingStatus
from bresa_core.trajectory_controller import TrajectoryController

KINDS = ("homing", "tare")


class TickRequest:
    def __init__(
        self,
        kind: str,
        tare_samples: int,
        tare_max_spread: float,
        homing_config: HomingConfig | None = None,
        tare_after: bool = False,
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        if kind == "homing" and homing_config is None:
            raise ValueError("a homing needs its HomingConfig")
        self.kind = kind
        self.doing = "homing" if kind == "homing" else "taring the F/T sensor"
        """What the controller is doing meanwhile, for an action it rejects."""
        self.tare_after = tare_after and kind == "homing"
        self._tare_settings = (tare_samples, tare_max_spread)
        WrenchTare(*self._tare_settings)  # bad settings: the error now, not at the tare
        self._homing_config = homing_config
        self.homing: Homing | None = None
        """The homing the ticks run (made at the first tick)."""
        self.tare: WrenchTare | None = None
        """The tare the ticks fill (a tare alone, or after the homing)."""
        self.outcome: tuple[bool, str] | None = None
        """(success, message) once ``step`` has ended it."""
        self.bias: np.ndarray | None = None
        """The F/T bias a successful tare measured (subtract it from the readings from now on)."""
        self._said = ""
        self.done = threading.Event()
        self.success, self.message = False, ""

    def step(self, controller: TrajectoryController, wrench_raw: np.ndarray, fresh_reading: bool) -> np.ndarray:
        """One tick on ``controller`` (its state observed for this tick): the torque to command. When the
        request ends here, ``outcome`` is set (and ``bias`` by a good tare) and the controller holds where
        the peg is. ``wrench_raw``: the sensor's reading before any bias, new when ``fresh_reading``."""
        if self.outcome is not None:
            return controller.command()
        if self.kind == "homing" and self.tare is None:
            if self.homing is None:
                self.homing = Homing(controller, self._homing_config)
            status, tau = self.homing.step()
            if tau is not None:
                return tau
            if status is not HomingStatus.DONE or not self.tare_after:
                return self._end(controller, status is HomingStatus.DONE, self.homing.message)
            self._said = self.homing.message + "; "  # at the start: the tare, holding there
        if self.tare is None:
            self.tare = WrenchTare(*self._tare_settings)
            controller.hold()
        elif fresh_reading and self.tare.add(wrench_raw):
            self.bias, said = self.tare.result()
            return self._end(controller, self.bias is not None, self._said + said)
        return controller.command()

    def _end(self, controller: TrajectoryController, success: bool, message: str) -> np.ndarray:
        self.outcome = (success, message)
        controller.hold()
        return controller.command()

    def answer(self, success: bool, message: str) -> None:
        """The service's answer (from the ticks' thread, or the service's own when no tick ends it)."""
        self.success, self.message = success, message
        self.done.set()
