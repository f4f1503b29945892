"""Argument types of the command line: each parses one option's text or says, in one line, what it expects."""
from __future__ import annotations

import argparse

import numpy as np


def strategies(text):
    from ..experiments.viapoint_bench import STRATEGIES
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in STRATEGIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated subset of {','.join(STRATEGIES)}, "
                                         f"got {text!r}")
    return names


def exploration(text):
    from ..experiments.viapoint_bench import STRATEGIES
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            var = float(value)
        except ValueError:
            var = -1.0
        if not sep or name.strip() not in STRATEGIES or not var > 0:
            raise argparse.ArgumentTypeError(f"expected STRATEGY=VARIANCE[,...] with a positive variance and "
                                             f"STRATEGY in {','.join(STRATEGIES)}, got {item!r}")
        out[name.strip()] = var
    return out


def optimizers(text):
    from ..experiments.optimizers import OPTIMIZERS
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in OPTIMIZERS]
    if bad or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of distinct optimizers of "
                                         f"{','.join(OPTIMIZERS)}, got {text!r}")
    return names


def optimizer(text):
    names = optimizers(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f"expected one optimizer, got {text!r}")
    return names[0]


def circle_variants(text, allow_best=False):
    from ..experiments.circle_bench import parse_variant
    names = tuple(v.strip() for v in text.split(",") if v.strip())
    try:
        for v in names:
            if not (allow_best and v == "best"):
                parse_variant(v)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of variants: {exc}") from None
    if not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of distinct variants, got {text!r}")
    return names


def mismatch_variants(text):
    return circle_variants(text, allow_best=True)


def variant_values(text):
    from ..experiments.circle_bench import parse_variant
    out = {}
    for item in text.split(","):
        name, sep, value = item.rpartition("=")          # r=4=2: variant r=4, variance 2
        try:
            var = float(value)
            parse_variant(name)
        except ValueError:
            var = -1.0
        if not sep or not var > 0 or not np.isfinite(var):
            raise argparse.ArgumentTypeError(f"expected VARIANT=VARIANCE[,...] with a positive variance and a variant "
                                             f"like r=4, cmu or cmu+dual, got {item!r}")
        out[name.strip()] = var
    return out


def positive_floats(text):
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        values = ()
    if not values or not all(np.isfinite(v) and v > 0 for v in values) or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of distinct positive numbers, got {text!r}")
    return values


def positive_ints(text):
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        values = ()
    if not values or not all(v > 0 for v in values) or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"expected a positive integer or a comma-separated list of distinct "
                                         f"positive integers, got {text!r}")
    return values


def positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def threads(text):
    from ...runtime.threads import parse_threads
    try:
        return parse_threads(text, "value")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("value: ")) from None
