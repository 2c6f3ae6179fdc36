"""Real-time scheduling of a node's 1 kHz thread (SCHED_FIFO), as ros2_control's controller manager sets
its update thread (its ``thread_priority`` parameter, default 50 there).

Under the default scheduler the sim's and the controller's ticks share the cores with the agent's
training and everything else, and are preempted for milliseconds at a time: the period error of the
real-time graph. A SCHED_FIFO thread runs until it blocks or yields to a thread of higher priority;
threads it starts later inherit the policy, the threads that exist already (rclpy's executor, the DDS
threads) keep theirs. Needs CAP_SYS_NICE (root, or an ``rtprio`` limit in
/etc/security/limits.conf, as the Franka setup asks for); without it the node says so and runs on.
Linux's RT throttling (``kernel.sched_rt_runtime_us``, 95% by default) keeps a spinning FIFO thread from
starving the machine.
"""

from __future__ import annotations

import os

from bresa_msgs_py.parameter_table import ParameterSpec

PRIORITY_RANGE = (1, 99)


def check_priority(value) -> int:
    """A ``thread_priority`` parameter: 0 (the default scheduler) or a SCHED_FIFO priority in 1-99."""
    priority = int(value)
    if priority != 0 and not PRIORITY_RANGE[0] <= priority <= PRIORITY_RANGE[1]:
        raise ValueError(f"thread_priority must be 0 (off) or in 1-99, got {value}")
    return priority


def thread_priority_spec(thread: str) -> ParameterSpec:
    """The ``thread_priority`` row of a node's parameter table (0 or 1-99: the range [0, 99]); ``thread``:
    whose thread it schedules."""
    return ParameterSpec(
        "thread_priority",
        0,
        f"SCHED_FIFO priority (1-99) of {thread}; 0: the default scheduler. Needs CAP_SYS_NICE or an rtprio limit; "
        "without it the node says so and runs on.",
        low=0,
        high=PRIORITY_RANGE[1],
    )


def configure_sched_fifo(priority: int) -> str | None:
    """SCHED_FIFO at ``priority`` (1-99) for the calling thread; 0 leaves the scheduling as it is. Returns
    None when done (or 0), else why not (a message for the node's log). ValueError outside 0-99."""
    priority = check_priority(priority)
    if priority == 0:
        return None
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO is not available on this platform"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: the calling thread
    except PermissionError:
        return (
            f"no permission for SCHED_FIFO priority {priority} (needs CAP_SYS_NICE or an rtprio limit); "
            "running with the default scheduler"
        )
    except OSError as exc:
        return f"SCHED_FIFO priority {priority} refused: {exc}; running with the default scheduler"
    return None
