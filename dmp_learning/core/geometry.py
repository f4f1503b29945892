"""Circles in 3-D: the best circle through points, and how far points are from a circle (ROS-free).

The circle task (:mod:`dmp_learning.tasks.circle`, Sec. IV-B) fits "the best circle" to a demonstrated wrist
path and costs rollouts against it; the built-in demonstrations (:mod:`dmp_learning.robot.teach`) guide the
tool around one.  Both use these pieces.

Circle fit (:func:`fit_circle`)
    1. Plane: the centroid of the points and the SVD of the centred points; the normal is the right singular
       vector of the smallest singular value (the total-least-squares plane: it minimises the sum of squared
       point-to-plane distances).
    2. The points are projected onto the plane and written in an orthonormal in-plane basis.
    3. Algebraic (Kasa) fit in 2-D: ``x^2 + y^2 = 2 a x + 2 b y + c`` by linear least squares gives the centre
       ``(a, b)`` and radius ``sqrt(c + a^2 + b^2)``.  It is biased towards small radii for partial arcs and
       noisy data, so it only starts
    4. the geometric fit: ``scipy.optimize.least_squares`` (analytic Jacobian) minimises the sum of squared
       in-plane point-to-circle distances ``sum (|p_i - centre| - R)^2`` over the centre and radius.
    Conventions: the normal is oriented so that the points run counterclockwise about it (positive signed
    area), ``u`` points from the centre towards the first point and ``v = normal x u``; the angle of a point
    is ``atan2((p - c).v, (p - c).u)``, so the first point has angle 0 and angles grow along the path.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import optimize

from .validation import finite_array, positive


@dataclass(frozen=True, eq=False)
class Circle:
    """A circle in 3-D: ``centre + radius (cos a u + sin a v)``.

    Attributes
    ----------
    centre : ndarray, shape (3,)
    normal : ndarray, shape (3,)
        Unit normal of the circle's plane, ``normal = u x v``.
    radius : float
    u, v : ndarray, shape (3,)
        Orthonormal basis of the plane; angle 0 is along ``u``, angle pi/2 along ``v``.
    """

    centre: np.ndarray
    normal: np.ndarray
    radius: float
    u: np.ndarray
    v: np.ndarray

    def __post_init__(self):
        for name in ("centre", "normal", "u", "v"):
            arr = finite_array(getattr(self, name), name, shape=(3,)).copy()
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "radius", positive(self.radius, "radius"))
        gram = np.array([self.u, self.v, self.normal]) @ np.array([self.u, self.v, self.normal]).T
        if not np.allclose(gram, np.eye(3), atol=1e-9) or not np.allclose(np.cross(self.u, self.v), self.normal,
                                                                         atol=1e-9):
            raise ValueError("u, v and normal must form a right-handed orthonormal basis (normal = u x v)")

    def point(self, angle):
        """Points of the circle at ``angle`` (rad, any shape) -> shape ``angle.shape + (3,)``."""
        a = np.asarray(angle, dtype=float)[..., None]
        return self.centre + self.radius * (np.cos(a) * self.u + np.sin(a) * self.v)

    def angle_of(self, points):
        """Angle (rad, in (-pi, pi]) of the projection of ``points`` (..., 3) onto the plane, about the centre."""
        d = np.asarray(points, dtype=float) - self.centre
        return np.arctan2(d @ self.v, d @ self.u)

    def nearest(self, points):
        """Nearest points of the circle to ``points`` (..., 3) (undefined on the axis: angle 0 is used there)."""
        return self.point(self.angle_of(points))

    def distance(self, points):
        """Distance (m) of ``points`` (..., 3) from the circle: ``sqrt(h^2 + (rho - R)^2)``."""
        d = np.asarray(points, dtype=float) - self.centre
        h = d @ self.normal
        rho = np.hypot(d @ self.u, d @ self.v)
        return np.hypot(h, rho - self.radius)

    def plane_offset(self, points):
        """Signed distance (m) of ``points`` (..., 3) from the circle's plane, along ``normal``."""
        return (np.asarray(points, dtype=float) - self.centre) @ self.normal


def fit_circle(points):
    """Best circle through 3-D points (plane by SVD, then a Kasa start and a geometric least-squares fit).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        At least 3 points, not all on one line.

    Returns
    -------
    Circle
        Oriented as described in the module docstring (points counterclockwise about ``normal``, first point
        at angle 0).
    """
    p = finite_array(points, "points", shape=(None, 3))
    if p.shape[0] < 3:
        raise ValueError(f"points must hold at least 3 points to fit a circle, got {p.shape[0]}")
    centroid = p.mean(axis=0)
    d = p - centroid
    _, s, vt = np.linalg.svd(d, full_matrices=False)
    if s[1] <= 1e-12 * max(s[0], 1e-300):
        raise ValueError("points must not all lie on one line (or coincide) to fit a circle")
    e1, e2 = vt[0], vt[1]
    x, y = d @ e1, d @ e2

    # Kasa: x^2 + y^2 = 2 a x + 2 b y + c
    a_mat = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(a_mat, x**2 + y**2, rcond=None)
    r0 = np.sqrt(max(c + a**2 + b**2, 1e-24))

    def residual(params):
        return np.hypot(x - params[0], y - params[1]) - params[2]

    def jacobian(params):
        dist = np.maximum(np.hypot(x - params[0], y - params[1]), 1e-300)
        return np.column_stack([-(x - params[0]) / dist, -(y - params[1]) / dist, -np.ones_like(x)])

    sol = optimize.least_squares(residual, np.array([a, b, r0]), jac=jacobian, method="lm",
                                 xtol=1e-15, ftol=1e-15, gtol=1e-15)
    a, b, radius = sol.x
    radius = abs(radius)  # (a negative R is never a minimum, but keep the result valid regardless)
    centre = centroid + a * e1 + b * e2

    # orientation: counterclockwise about the normal (positive signed area of the polygon of points)
    xs, ys = x - a, y - b
    area = 0.5 * np.sum(xs * np.roll(ys, -1) - np.roll(xs, -1) * ys)
    normal = np.cross(e1, e2)
    if area < 0:
        normal = -normal
    first = p[0] - centre
    first = first - (first @ normal) * normal
    if np.linalg.norm(first) < 1e-12:
        first = e1 - (e1 @ normal) * normal
    u = first / np.linalg.norm(first)
    v = np.cross(normal, u)
    return Circle(centre=centre, normal=normal / np.linalg.norm(normal), radius=float(radius), u=u, v=v)


class TrackingError(NamedTuple):
    """RMS and maximum deviation (m); floats for one path, arrays of shape (K,) for a batch."""

    rms: float | np.ndarray
    max: float | np.ndarray


def tracking_error(circle, points, targets=None):
    """Deviation of a wrist path from the circle (``targets=None``) or from time-indexed target points.

    Parameters
    ----------
    circle : Circle
    points : array_like, shape (N, 3) or (K, N, 3)
        Wrist positions (m), e.g. :func:`~dmp_learning.tasks.circle.wrist_path` of a trajectory.
    targets : array_like, shape (N, 3), optional
        Target points; if given, the distance ``|points_i - targets_i|`` is reported instead of the distance
        to the nearest point of the circle.

    Returns
    -------
    TrackingError
        ``rms`` and ``max`` over the N steps, per path.
    """
    points = finite_array(points, "points", ndim=(2, 3))
    if points.shape[-1] != 3:
        raise ValueError(f"points must have shape (N, 3) or (K, N, 3), got {points.shape}")
    if targets is None:
        dist = circle.distance(points)
    else:
        targets = finite_array(targets, "targets", shape=(points.shape[-2], 3))
        dist = np.linalg.norm(points - targets, axis=-1)
    rms, peak = np.sqrt(np.mean(dist**2, axis=-1)), np.max(dist, axis=-1)
    if points.ndim == 2:
        return TrackingError(float(rms), float(peak))
    return TrackingError(rms, peak)


class CircleShape(NamedTuple):
    """How close a path is to a circle: the fitted circle, ``residual`` (RMS distance of the points from it
    divided by its radius) and ``sweep_deg`` (the range of the points' unwrapped angle about its centre, deg)."""

    circle: Circle
    residual: float
    sweep_deg: float


def circle_shape(points):
    """:func:`fit_circle` of ``points`` (N, 3) with the two measures
    :func:`~dmp_learning.tasks.circle.check_circle` judges it by.

    Both are needed: a straight or gently curved reach fits a large circle with a small residual (the points
    lie on a short arc of it) but sweeps only a few degrees about its centre; an L-shaped reach sweeps about
    half a turn and leaves a residual of over 10 % of the radius.  The built-in demonstrations
    (:func:`~dmp_learning.robot.teach.circle_demonstration`, :func:`~dmp_learning.robot.teach.coaching_demonstration`)
    have residuals of 1.2-3.4 % and sweep 359-360 degrees.
    """
    p = finite_array(points, "points", shape=(None, 3))
    circle = fit_circle(p)
    residual = float(np.sqrt(np.mean(circle.distance(p) ** 2)) / circle.radius)
    angles = np.unwrap(circle.angle_of(p))
    return CircleShape(circle, residual, float(np.degrees(angles.max() - angles.min())))
