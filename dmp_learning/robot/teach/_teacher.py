"""What the teacher does wrong: timing, wobble and grip drift, all smooth and drawn from one generator."""
from __future__ import annotations

import numpy as np

from ...core.validation import non_negative, positive


def _settings(duration, rate, radius, hold, noise_std, ramp, speed_variation):
    """The demonstration's scalar arguments, checked (ValueError naming the bad one)."""
    duration = positive(duration, "duration")
    rate = positive(rate, "rate")
    radius = positive(radius, "radius")
    hold = non_negative(hold, "hold")
    noise_std = non_negative(noise_std, "noise_std")
    ramp = positive(ramp, "ramp")
    if ramp > duration / 2:
        raise ValueError(f"ramp must be at most duration / 2 = {duration / 2}, got {ramp}")
    speed_variation = non_negative(speed_variation, "speed_variation")
    return duration, rate, radius, hold, noise_std, ramp, speed_variation


def _imperfections(rng, duration, rate, radius, hold, ramp, speed_variation, n_grip):
    """The teacher's timing, wobble and grip drift, drawn from ``rng`` in a fixed order: ``(t, p, dr, dn, grip)``
    with ``p`` the progress along the loop, ``dr``/``dn`` the radial and out-of-plane offsets (m) and ``grip``
    (N, n_grip) the drift of the wrist joints (rad)."""
    n = int(round((duration + 2.0 * hold) * rate)) + 1
    t = np.arange(n) / rate
    t_loop = np.clip(t - hold, 0.0, duration)
    p = _progress(rng, t_loop, duration, ramp, speed_variation)
    # during the holds t_loop is clamped to 0 / duration, so p is exactly 0 / 1 there

    scale = radius / 0.10
    dr = _smooth_random(rng, p, 4, 0.5, 5.0) * rng.uniform(0.006, 0.010) * scale
    dn = _smooth_random(rng, p, 3, 0.5, 3.0) * rng.uniform(0.002, 0.005) * scale
    # the teacher aims for the start point: three quarters of the end's miss is taken out gradually
    dr -= 0.75 * (dr[-1] - dr[0]) * p
    dn -= 0.75 * (dn[-1] - dn[0]) * p
    grip = np.empty((n, n_grip))
    for j in range(n_grip):
        drift = _smooth_random(rng, p, 3, 0.3, 1.5)
        drift -= drift[0]
        drift /= np.max(np.abs(drift))
        grip[:, j] = drift * rng.uniform(0.05, 0.15) * rng.choice([-1.0, 1.0])
    return t, p, dr, dn, grip


def _progress(rng, t_loop, duration, ramp, speed_variation):
    """Progress p(t) in [0, 1] over the loop's times (from 0): normalised integral of the speed profile."""
    envelope = _smoothstep(t_loop / ramp) * _smoothstep((duration - t_loop) / ramp)
    freqs = rng.uniform(0.05, 0.4, 4)
    phases = rng.uniform(0.0, 2.0 * np.pi, 4)
    g = np.sin(2.0 * np.pi * np.outer(t_loop, freqs) + phases).sum(axis=1)
    g *= speed_variation / np.sqrt(2.0)  # each unit sinusoid has variance 1/2; 4 of them -> std sqrt(2)
    speed = envelope * np.exp(g)
    p = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t_loop))])
    return p / p[-1]


def _smooth_random(rng, x, n_terms, f_low, f_high):
    """Sum of ``n_terms`` sinusoids of random frequency in [f_low, f_high] (cycles per unit of ``x``), random
    phase and amplitude ~ 1/f, scaled so that its peak magnitude over ``x`` is 1."""
    freqs = rng.uniform(f_low, f_high, n_terms)
    phases = rng.uniform(0.0, 2.0 * np.pi, n_terms)
    amps = rng.uniform(0.5, 1.0, n_terms) / freqs
    y = np.sin(2.0 * np.pi * np.outer(x, freqs) + phases) @ amps
    return y / np.max(np.abs(y))


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _wobbly_targets(circle, radius, start_angle, p, dr, dn):
    phi = start_angle + 2.0 * np.pi * p
    rho = (radius + dr)[:, None]
    return (circle.centre + rho * (np.cos(phi)[:, None] * circle.u + np.sin(phi)[:, None] * circle.v)
            + dn[:, None] * circle.normal)
