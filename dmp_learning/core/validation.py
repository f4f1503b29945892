"""Argument checks shared by every layer: every failure is a ValueError naming the argument and the expected form.

:func:`nonfinite` is the one rule for NaN and infinite joint-state samples (the recorder and the bag reader).
"""
from __future__ import annotations

import numpy as np


def finite_array(value, name, ndim=None, shape=None):
    """``value`` as a float array, checked for dimension, shape (``None`` entries are free) and finiteness."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {type(value).__name__}") from exc
    if ndim is not None and arr.ndim not in np.atleast_1d(ndim):
        raise ValueError(f"{name} must have {_describe(ndim, shape)}, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(want is not None and want != got for want, got in zip(shape, arr.shape)):
            raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ValueError(f"{name} must be finite: {bad} NaN or infinite value(s) found")
    return arr


def increasing_times(t, name="t"):
    """A 1-D, finite, strictly increasing time vector."""
    t = finite_array(t, name, ndim=1)
    if t.size < 2:
        raise ValueError(f"{name} must hold at least 2 samples, got {t.size}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise ValueError(f"{name} must be strictly increasing: {name}[{i + 1}] = {t[i + 1]!r} "
                         f"does not follow {name}[{i}] = {t[i]!r}")
    return t


def positive(value, name):
    """A finite number > 0, as a float."""
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a positive number, got {value!r}") from exc
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return value


def non_negative(value, name):
    """A finite number >= 0, as a float."""
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a non-negative number, got {value!r}") from exc
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a non-negative number, got {value!r}")
    return value


def count(value, name, low=1, high=None):
    """An integer in ``[low, high]``."""
    is_integer = (not isinstance(value, bool)) and _is_number(value) and float(value).is_integer()
    if not is_integer:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        bound = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an integer {bound}, got {value}")
    return value


def choice(value, name, options):
    if value not in options:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, options))}; got {value!r}")
    return value


def joint_difference(expected, got, owner="the model"):
    """How the joint names ``got`` differ from ``expected`` (``owner``'s), in one line; ``""`` when they are the
    same names in the same order.

    E.g. ``"missing j7; not in the model: gripper; listed twice: j1"``, or ``"the same joints in another order"``.
    The model's file, the learner's workers and the generator's robot are all matched by it.
    """
    expected, got = [str(n) for n in expected], [str(n) for n in got]
    if expected == got:
        return ""
    missing = [n for n in expected if n not in got]
    extra = [n for n in got if n not in expected]
    twice = sorted({n for n in got if got.count(n) > 1})
    parts = ([f"missing {', '.join(missing)}"] if missing else []) + \
            ([f"not in {owner}: {', '.join(extra)}"] if extra else []) + \
            ([f"listed twice: {', '.join(twice)}"] if twice else [])
    return "; ".join(parts) or "the same joints in another order"


def nonfinite(joints, q, qd=None):
    """The recorder's rule for NaN and infinite values: the joints of interest whose position (or, when the
    sample carries velocities, velocity) is not finite, as labels; a sample with any is not recorded.
    :class:`dmp_learning.runtime.recording.RecordingGate` refuses such samples and
    :func:`dmp_learning.bags.reader.joint_states` drops them from any recorder's bag."""
    bad = [j for j, a in zip(joints, q) if not np.isfinite(a)]
    return bad + [f"{j} (velocity)" for j, a in zip(joints, () if qd is None else qd) if not np.isfinite(a)]


def _is_number(value):
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def _shape_text(shape):
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"


def _describe(ndim, shape):
    if shape is not None:
        return f"shape {_shape_text(shape)}"
    dims = " or ".join(str(n) for n in np.atleast_1d(ndim))
    return f"{dims} dimension(s)"
