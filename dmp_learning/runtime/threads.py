"""How many threads the BLAS (OpenBLAS, MKL, BLIS) and OpenMP of one process use.

The demo and the launch files run a learner, simulators and generators side by side, and a DMP rollout is a
few small matrix products.  With the libraries' default, one thread per core in every process, the
processes' thread pools compete for the same cores: under load a 7-DoF rollout of 10,000 steps took ten times
as long as with one thread.  So each node runs with ``DMP_LEARNING_BLAS_THREADS`` threads:

* unset: 1, unless the environment already sets one of the libraries' own variables
  (``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``, ...), which then stand as they are;
* a whole number N >= 1: N, whatever those variables say;
* 0: the libraries' own choice (their variables if set, else one thread per core).

The libraries read their variables once, when they are loaded, so :func:`limit_blas_threads` must run before
numpy is imported: the nodes package calls it on import, before any node module imports numpy.  This module
imports nothing but ``os``.
"""
from __future__ import annotations

import os

VARIABLE = "DMP_LEARNING_BLAS_THREADS"
DEFAULT = 1
#: what OpenBLAS (pthreads or OpenMP build), MKL, BLIS, Apple's Accelerate and OpenMP itself read
LIBRARY_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                     "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def parse_threads(text, name=VARIABLE):
    """``text`` as a thread count (a whole number >= 0); ValueError naming ``name`` otherwise."""
    try:
        n = int(str(text).strip())
    except ValueError:
        n = -1
    if n < 0:
        raise ValueError(f"{name}: expected a whole number of threads >= 0 (0: the libraries' default), "
                         f"got {text!r}")
    return n


def limit_blas_threads(environ=os.environ):
    """Set the libraries' thread variables in ``environ`` from ``DMP_LEARNING_BLAS_THREADS`` (see the module
    docstring); returns the count set, or None where the environment's or the libraries' choice stands."""
    given = environ.get(VARIABLE)
    if given is None:
        if any(v in environ for v in LIBRARY_VARIABLES):
            return None
        n = DEFAULT
    else:
        n = parse_threads(given)
        if n == 0:
            return None
    for v in LIBRARY_VARIABLES:
        environ[v] = str(n)
    return n


def child_env(threads, environ=None):
    """A copy of ``environ`` (default: this process's) for child processes that each run ``threads`` BLAS
    threads: ``DMP_LEARNING_BLAS_THREADS`` set, and for N >= 1 the libraries' variables too, so that a child
    which is not one of our nodes follows as well; for 0 those stay as they are in ``environ``."""
    env = dict(os.environ if environ is None else environ)
    n = parse_threads(threads, "threads")
    env[VARIABLE] = str(n)
    if n:
        env.update({v: str(n) for v in LIBRARY_VARIABLES})
    return env
