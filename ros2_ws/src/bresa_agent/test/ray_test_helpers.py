"""Ray in the tests stays on loopback: each test that starts a local Ray runs it in a private network
namespace of its own (``unshare -n``, then ``ip link set lo up``), where the only interface is ``lo``.
Outside one, Ray starts its GCS and raylet on the machine's interface address (what
``ray.util.get_node_ip_address()`` finds), even with ``_node_ip_address="127.0.0.1"``."""

import shutil
import subprocess

import pytest

PRIVATE_NETWORK = ["unshare", "-n", "sh", "-c", 'ip link set lo up && exec "$@"', "sh"]
"""The prefix that runs a command in a network namespace of its own with loopback up: ``unshare`` and
``sh`` exec it, so that its process id (the one a test signals) is the command's."""


def private_network(cmd: list[str]) -> list[str]:
    """``cmd`` run in a private network namespace; skips the test where this process may not make one
    (``unshare -n`` needs root or a user namespace)."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.skip("a private network namespace needs unshare and ip (util-linux, iproute2)")
    probe = subprocess.run([*PRIVATE_NETWORK, "true"], capture_output=True, text=True, check=False)
    if probe.returncode != 0:
        pytest.skip(f"cannot make a private network namespace here: {probe.stderr.strip()}")
    return [*PRIVATE_NETWORK, *cmd]
