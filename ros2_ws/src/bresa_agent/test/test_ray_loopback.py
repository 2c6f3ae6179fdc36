"""A local Ray started as the tests start it (``ray_test_helpers.private_network``) is on 127.0.0.1: the
node it reports, the address its tasks see, its GCS (which answers the ``--ray HOST:PORT`` check and
takes a backend given that address)."""

import subprocess
import sys

from ray_test_helpers import private_network

_RAY_ON_LOOPBACK = """
import logging

import ray

from bresa_agent.training.jobs import RayBackend, _check_reachable

ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
gcs = ray.get_runtime_context().gcs_address
print("node", ray.nodes()[0]["NodeManagerAddress"])
print("driver", ray.util.get_node_ip_address())
print("task", ray.get(ray.remote(lambda: ray.util.get_node_ip_address()).remote()))
print("gcs", gcs)
_check_reachable(gcs)  # a Ray GCS answers as the --ray HOST:PORT check expects
backend = RayBackend(gcs, None)  # (Ray is up: the address is checked, and the running instance is used)
print("backend_cpus", backend.workers)
ray.shutdown()
"""


def test_a_local_ray_in_the_tests_private_network_is_on_loopback():
    done = subprocess.run(
        private_network([sys.executable, "-c", _RAY_ON_LOOPBACK]),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    said = dict(line.split(" ", 1) for line in done.stdout.splitlines() if " " in line)
    assert said["node"] == "127.0.0.1" and said["driver"] == "127.0.0.1" and said["task"] == "127.0.0.1", said
    assert said["gcs"].startswith("127.0.0.1:"), said
    assert said["backend_cpus"] == "1", said
