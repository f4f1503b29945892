"""What every node process sets before it starts ROS, without ROS: where DDS discovers peers, and how the
allocator treats the trajectory-sized buffers of the bulk messages."""
from __future__ import annotations

import os

DISCOVERY_DEFAULT = "LOCALHOST"


def configure_dds(environ=os.environ):
    """Discovery on this machine only unless the user chose otherwise, and, in that case, a Fast DDS profile
    whose shared-memory segment holds a whole trajectory (``config/fastdds_localhost.xml``)."""
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DISCOVERY_DEFAULT)
    if environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "FASTRTPS_DEFAULT_PROFILES_FILE" not in environ:
        from ..core.resources import config_file
        profile = config_file("fastdds_localhost.xml")
        if profile.is_file():
            environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return environ


# The bulk messages are trajectory-sized (a 20 s, 500 Hz rollout result is 3.8 MB) and every one passes through
# several fresh buffers (packing, serialisation, the middleware, the bag).  glibc's malloc gives freed blocks of
# that size back to the operating system, so each message maps and faults its pages in again, thousands of page
# faults per rollout and each one slow on a virtual machine.  Keeping freed memory (up to this much) for reuse
# removes them; a process's resident size then stays at its peak.
KEEP_FREED_BYTES = 256 * 2**20
_MMAP_THRESHOLD_MAX = 32 * 2**20      # glibc's largest M_MMAP_THRESHOLD on 64-bit systems


def keep_freed_memory(limit=KEEP_FREED_BYTES):
    """Tell glibc's allocator to keep up to ``limit`` bytes of freed memory (``M_TRIM_THRESHOLD``) and to serve
    blocks up to 32 MB from it (``M_MMAP_THRESHOLD``) instead of mapping each anew.  Returns whether it
    applied (False where the C library is not glibc)."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(mallopt(m_trim_threshold, int(limit))) and bool(mallopt(m_mmap_threshold,
                                                                        min(int(limit), _MMAP_THRESHOLD_MAX)))
