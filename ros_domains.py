"""The DDS domains of this pytest session. Every test that starts ROS nodes takes its ``ROS_DOMAIN_ID`` from
``ros_domain(n)``: the session's ``base + n``. The session picks ``base`` by taking an exclusive ``flock`` on the
first free one of ``SLOTS`` lock files (``slot-<k>.lock`` in ``/tmp/bresa-test-domains``, or in
``$BRESA_TEST_DOMAINS``) and holds it until the process exits, so test sessions that run side by side on one
machine (CI and a developer, two clones) get disjoint blocks of domains and their nodes never meet. The kernel
drops the lock when the process ends, however it ends: a killed session leaves no stale slot.

The suite's root ``conftest.py`` takes the slot at start-up, names it in pytest's header and sets the session's
domain 0 in ``os.environ``, so that a process a test starts without naming a domain lands in the block too.
The processes a test starts inherit its domain through their environment."""

import fcntl
import os
import sys
import tempfile
from pathlib import Path

FIRST = 1
"""The first block's first domain (0 is ROS's default, where a developer's own nodes run)."""
BLOCK = 45
"""Domains per session: every ``n`` the suite asks for is below it."""
SLOTS = 5
"""Blocks, hence sessions at once. The last domain, FIRST + SLOTS * BLOCK - 1 = 225, is within the DDS domain ids
that Fast DDS's port formula admits (0-232: 7400 + 250 * domain + the participant's offset, under 65536). The
first two blocks are within 0-101, the ids that ROS's documentation calls safe from Linux's ephemeral ports."""

_held: tuple[int, int] | None = None
"""(slot, the locked file's descriptor): the descriptor stays open for the life of the process."""
_claims: dict[int, str] = {}
"""n -> the file that asked for it first."""


def lock_dir() -> Path:
    """Where the slots' lock files are: ``$BRESA_TEST_DOMAINS``, else ``bresa-test-domains`` in the temp dir."""
    return Path(os.environ.get("BRESA_TEST_DOMAINS") or Path(tempfile.gettempdir()) / "bresa-test-domains")


def _open(path: Path) -> int:
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except PermissionError:  # another user's file: a read-only descriptor locks it as well
        return os.open(path, os.O_RDONLY | os.O_CLOEXEC)


def _holder(path: Path) -> str:
    try:
        return path.read_text().strip() or "?"
    except OSError:
        return "?"


def take_slot(where: Path | None = None) -> tuple[int, int]:
    """Lock the first free slot in ``where`` (default ``lock_dir()``) without waiting; (slot, descriptor), or
    RuntimeError naming the processes that hold them all."""
    where = where or lock_dir()
    try:
        where.mkdir(parents=True)
        os.chmod(where, 0o1777)  # (as /tmp: every user's sessions take slots here)
    except FileExistsError:
        pass
    for k in range(SLOTS):
        path = where / f"slot-{k}.lock"
        fd = _open(path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        try:  # who holds it, for the message below (best effort: another user's file is read-only)
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:
            pass
        return k, fd
    holders = ", ".join(_holder(where / f"slot-{k}.lock") for k in range(SLOTS))
    raise RuntimeError(
        f"all {SLOTS} ROS domain slots in {where} are held by other test sessions (pids {holders}): wait for one to end"
    )


def session_slot() -> int:
    """This process's slot, taken on the first call and held until the process exits."""
    global _held
    if _held is None:
        _held = take_slot()
    return _held[0]


def block() -> range:
    """This session's domains."""
    base = FIRST + session_slot() * BLOCK
    return range(base, base + BLOCK)


def ros_domain(n: int) -> str:
    """The session's domain ``n`` (0 <= n < BLOCK), as ``ROS_DOMAIN_ID`` takes it. An ``n`` belongs to the file
    that asks for it first; another file asking for the same ``n`` is a ValueError (give each test that needs a
    domain of its own a free ``n``: ``grep -rn ros_domain``)."""
    if not 0 <= n < BLOCK:
        raise ValueError(f"ros_domain: n must be in [0, {BLOCK}), got {n}")
    caller = sys._getframe(1).f_code.co_filename
    owner = _claims.setdefault(n, caller)
    if owner != caller:
        raise ValueError(f"ros_domain({n}) is {owner}'s; {caller} asks for it too: give it a free n")
    return str(block()[n])
