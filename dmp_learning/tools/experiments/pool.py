"""The process pool the benchmarks run their groups in.

Worker processes start from a fork server, not by forking the caller: a caller with threads (an rclpy
executor, the DDS middleware's, a BLAS pool, a test runner that built nodes in-process) cannot be forked
safely, as only the forking thread survives in the child and locks other threads held stay held.  The fork
server is a fresh single-threaded process; each worker imports the module of the function it runs.
"""
import multiprocessing
from concurrent.futures import ProcessPoolExecutor


def process_pool(jobs):
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``jobs`` workers forked from a fork server."""
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("forkserver"))
