"""ROS_DOMAIN_IDs held for as long as they are used, so that tests and campaigns running
at once on this machine never share one. A claim is an exclusive lock on a file; the
kernel drops it when its holder exits, however it exits."""
from __future__ import annotations

import fcntl
import os
import random
from collections.abc import Iterator
from contextlib import contextmanager

# Fast DDS derives its ports from the domain id; ids above 232 do not fit in 16 bits.
# The default domain of ros2_ws/setup.bash (42) and the low ids users pick stay free.
POOL = range(100, 233)
LOCK_DIR = "/tmp/c130_ftc_domain_locks"


@contextmanager
def claimed_domain_id() -> Iterator[int]:
    os.makedirs(LOCK_DIR, exist_ok=True)
    candidates = list(POOL)
    random.shuffle(candidates)
    for candidate in candidates:
        handle = open(os.path.join(LOCK_DIR, str(candidate)), "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield candidate
        finally:
            handle.close()
        return
    raise RuntimeError(f"every ROS_DOMAIN_ID in {POOL.start}-{POOL.stop - 1} is in use")
