"""``bresa faults --quick --json``: the fault catalogue, a few trials of each fault, against the real
components (subprocesses of ``bresa train``, ``study``, ``evaluate`` and of the node graph on its own DDS
domain, loopback only); every row passes. ``make faults`` runs the full counts into ``results/faults/``."""

import json
import os
import shutil
import subprocess
import sys

from bresa_agent.faults import catalogue

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(31)


def _can_mount_a_tmpfs() -> bool:
    """Whether this user can mount a tmpfs in a mount namespace of its own (the full-disk faults' way)."""
    unshare = shutil.which("unshare")
    if unshare is None:
        return False
    ns = [unshare, "-m"] if os.geteuid() == 0 else [unshare, "-r", "-m"]
    cmd = [*ns, "sh", "-c", "d=$(mktemp -d) && mount -t tmpfs -o size=1m tmpfs $d && umount $d && rmdir $d"]
    return subprocess.run(cmd, capture_output=True, timeout=30).returncode == 0


def test_every_fault_of_the_quick_catalogue_passes():
    done = subprocess.run(
        [sys.executable, "-m", "bresa_agent.cli", "faults", "--quick", "--json", "--domain", DOMAIN_ID],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert done.stdout.strip(), done.stderr[-3000:]
    result = json.loads(done.stdout)
    rows = result["rows"]
    assert [r["fault"] for r in rows] == [f.name for f in catalogue()]
    mount = _can_mount_a_tmpfs()
    failed = [r for r in rows if not r["passed"] and (mount or "tmpfs" not in r["happened"])]
    assert not failed, "\n".join(f"{r['fault']}: {r['happened']}" for r in failed)
    assert done.returncode == (0 if mount else 1), done.stderr[-3000:]
    assert all(r["trials"] >= 1 for r in rows)
    print(f"quick catalogue: {len(rows)} faults in {result['wall_s']:.0f} s")
