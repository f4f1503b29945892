"""Batch computed-torque simulation of a joint-space reference on a rigid-body plant (Pinocchio, ROS-free).

Control law (at the control rate, on the *nominal* model: the :class:`~dmp_learning.robot.model.RobotModel`
given to the simulator, armature included)::

    a_cmd = qdd_ref + Kd (qd_ref - qd_m) + Kp (q_ref - q_m)
    tau   = M(q_m) a_cmd + h(q_m, qd_m)   = pinocchio.rnea(model, data, q_m, qd_m, a_cmd)
    tau   = clip(tau, -tau_max, tau_max)                  (effort saturation)

where ``q_m, qd_m`` are the measured state (true state + optional Gaussian noise) and ``h`` holds the
Coriolis, centrifugal and gravity terms.  With a perfect model, no saturation and no noise the joint error
obeys ``e'' + Kd e' + Kp e = 0`` in continuous time; the defaults ``Kp = wn^2``, ``Kd = 2 zeta wn`` with
``wn = 30 rad/s``, ``zeta = 1`` give a critically damped error with a 1/30 s time constant.

Plant
    ``qdd = pinocchio.aba(plant, q, qd, tau - B qd)``: the nominal model plus the mismatch terms present only in
    the plant: a point mass ``payload`` (kg) at ``payload_frame`` (default: the robot's end-effector frame;
    the WAM's ``wrist_centre``), added to the inertia of that frame's parent joint, and viscous joint friction
    ``B = viscous_friction`` (N m s/rad).  A different plant model can be passed as ``plant``.
Integration
    Semi-implicit (symplectic) Euler with the torque held over the control period (zero-order hold), split into
    ``substeps`` plant steps of ``h = 1 / (rate * substeps)``: ``qd += h qdd(q, qd); q += h qd``.  Each
    control period shifts the position by ``dt^2 qdd (1 + 1/substeps) / 2`` instead of the exact ``dt^2 qdd / 2``,
    so even a perfect model tracks with a small lag of about ``(Kd / Kp) dt qdd / (2 substeps)`` (1e-4 rad for
    ``qdd = 3 rad/s^2`` at 1 kHz).  ``integrator="rk4"`` uses classical Runge-Kutta per substep instead (four
    ``aba`` calls, same zero-order-hold torque), as a reference.
Joint limits
    After each plant step ``q`` is clamped to ``[q_lower, q_upper]`` and the velocity component of a clamped
    joint that points out of the range is set to zero (a perfectly inelastic stop; a velocity pointing back
    into the range is kept).  ``limit_hits`` counts the control samples whose state was clamped.
Reference
    ``t_ref`` may have any (uniform or not) sampling; ``q_ref``, ``qd_ref`` and ``qdd_ref`` are each linearly
    interpolated to the control grid ``t_ref[0] + k / rate`` (``k = 0 .. floor(duration * rate)``).  The three
    interpolants are not exactly consistent with one another; the resulting error is O(h_ref^2).
Noise
    Gaussian, zero mean, standard deviation ``noise_std`` on the measured positions and ``velocity_noise_std``
    (default: ``noise_std``) on the measured velocities; drawn from ``numpy.random.default_rng(seed)`` created
    with the simulator, so a simulator's successive runs get fresh noise and two simulators with the same seed
    produce identical runs.  A run draws all its noise before it steps: for each rollout in batch order, the
    position noise of all its control samples, then their velocity noise.  Rollout k of a batch of K therefore
    gets exactly the noise the k-th of K successive single runs would get, and the batch's results equal those
    K single runs bit for bit.  The measurements are what the controller sees and what ``SimResult.q``/``qd``
    report; the true plant state is in ``q_true``/``qd_true``.
Friction stability
    The friction term is integrated explicitly; :meth:`ComputedTorqueSim.run` raises ``ValueError`` when
    ``h * lambda_max(B^1/2 M^-1 B^1/2)`` at the start state reaches the integrator's stability limit (2 for
    semi-implicit Euler), with the number of substeps needed.  Keep ``h lambda`` below 1 for accurate results.
Batches
    The K rollouts of a batch are stepped together: each control step makes one ``pinocchio.rneaInParallel``
    call for the controller and one ``pinocchio.abaInParallel`` call per plant evaluation, on (nv, K) blocks,
    and does the control law, saturation, integration and joint-limit handling as numpy operations on (K, nv)
    blocks.  Every rollout sees only its own numbers (clamping or zeroing a velocity touches only the joints of
    the rollouts that left their range), so a rollout's result does not depend on the rest of the batch.  A
    single trajectory is a batch of one.  ``abaInParallel`` runs ``aba`` in Pinocchio's WORLD convention, which
    differs from ``pinocchio.aba``'s default (LOCAL) by rounding only (1e-13 relative).
Exact cancellation
    When the plant is the controller's model (no payload, friction or other ``plant``), the measurements carry
    no noise and the integrator is one semi-implicit Euler step per control period, ``aba`` is evaluated at the
    very state ``rnea`` was: ``aba(q, qd, rnea(q, qd, a_cmd)) = M^-1 (M a_cmd + h - h) = a_cmd``.  At every
    control step the simulator then takes ``qdd = a_cmd`` for every rollout none of whose joints saturates (the
    two differ by rounding, about 1e-13 relative), and calls ``aba`` only when some rollout saturates, for
    those; any other plant always calls ``aba``.  Each rollout's result is therefore the same in any batch.
    This is the perfect-model case of computed torque, not an approximation: the mismatched plant (payload,
    friction) always runs ``aba``.  ``exact_cancellation=False`` turns it off (the speed benchmark times both).
Speed
    ``benchmarks/bench_sim.py`` times a batch per rollout and step against one ``pinocchio.rnea`` + one
    ``pinocchio.aba`` call, with and without exact cancellation; its figures are in docs/results.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.validation import choice, count, finite_array, increasing_times, non_negative, positive
from ._stepping import Stepper, Trace, resample, same_grid
from .model import RobotModel

INTEGRATORS = ("semi-implicit-euler", "rk4")
OUTPUTS = ("reference", "control")


@dataclass
class SimResult:
    """Output of :meth:`ComputedTorqueSim.run`.

    Shapes are ``(M, nv)`` for one trajectory and ``(K, M, nv)`` for a batch of K, with M the number of
    output samples (reference or control times); counts are ints, or arrays of shape ``(K,)`` for a batch.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Output times (s).
    q, qd : ndarray
        Measured joint positions (rad) and velocities (rad/s): the plant state plus measurement noise.
    qdd : ndarray
        Plant joint accelerations (rad/s^2) at the start of each control period.
    effort : ndarray
        Applied joint torques (N m), after saturation, held over each control period.
    saturated : int or ndarray
        Number of control samples at which at least one joint's torque was saturated.
    limit_hits : int or ndarray
        Number of control samples at which at least one joint was clamped to its position limit.
    q_true, qd_true : ndarray
        Plant state without measurement noise.
    q_ref, qd_ref : ndarray
        Reference at the output times.
    saturated_per_joint, limit_hits_per_joint : ndarray, shape (nv,) or (K, nv)
        The same counts per joint.
    overspeed : int or ndarray
        Number of control samples at which some ``|qd_true|`` exceeded the robot's velocity limit (not
        enforced, only reported).
    rate : float
        Control rate (Hz).
    output : str
        ``"reference"`` or ``"control"``: which time grid the arrays are on.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    effort: np.ndarray
    saturated: int | np.ndarray
    limit_hits: int | np.ndarray
    q_true: np.ndarray
    qd_true: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    saturated_per_joint: np.ndarray
    limit_hits_per_joint: np.ndarray
    overspeed: int | np.ndarray
    rate: float
    output: str

    def tracking_error(self):
        """``q_true - q_ref`` (rad), same shape as :attr:`q`."""
        return self.q_true - self.q_ref


class ComputedTorqueSim:
    """Computed-torque controller on a (possibly mismatched) rigid-body plant, simulated offline.

    Parameters
    ----------
    robot : RobotModel
        Nominal model, used by the controller (and, with the mismatch terms below, by the plant).
    kp, kd : float or array_like, shape (nv,)
        Proportional (1/s^2) and derivative (1/s) gains of the error dynamics; default ``wn^2`` and
        ``2 zeta wn`` with ``wn = 30 rad/s``, ``zeta = 1``.
    rate : float
        Control rate (Hz), default 1 kHz.
    payload : float
        Point mass (kg) carried by the plant only, at ``payload_frame``.
    viscous_friction : float or array_like, shape (nv,)
        Viscous joint friction (N m s/rad) of the plant only.
    noise_std : float or array_like, shape (nv,)
        Standard deviation of the position measurement noise (rad).
    seed : int or None
        Seed of the simulator's ``numpy.random.Generator``.
    integrator : {"semi-implicit-euler", "rk4"}
        Plant integrator (see the module docstring).
    substeps : int
        Plant steps per control period (torque held constant over them).
    velocity_noise_std : float or array_like, optional
        Standard deviation of the velocity measurement noise (rad/s); default ``noise_std``.
    payload_frame : str, optional
        Frame carrying the payload; default ``robot.ee_frame``.
    plant : RobotModel, optional
        Plant model if it should differ from ``robot`` in more than payload and friction (same nv); its
        position and effort limits are the ones enforced.
    num_threads : int
        Threads for Pinocchio's batched ``rnea``/``aba`` (OpenMP; default 1).  The results do not depend on it;
        more threads pay only for large batches on idle cores.
    exact_cancellation : bool
        Skip the plant's ``aba`` at the control steps where computed torque cancels the plant's dynamics exactly
        (see "Exact cancellation" in the module docstring); default True.  False always calls ``aba``.

    Raises
    ------
    ValueError
        For gains, rates, masses, friction or noise levels of the wrong shape or sign, or a model whose
        configuration is not a plain vector (nq != nv).
    """

    def __init__(self, robot: RobotModel, kp=900.0, kd=60.0, rate=1000.0, payload=0.0, viscous_friction=0.0,
                 noise_std=0.0, seed=0, integrator="semi-implicit-euler", substeps=1, velocity_noise_std=None,
                 payload_frame=None, plant: RobotModel | None = None, num_threads=1, exact_cancellation=True):
        if not isinstance(robot, RobotModel):
            raise ValueError(f"robot must be a RobotModel (see load_robot), got {type(robot).__name__}")
        plant = robot if plant is None else plant
        if not isinstance(plant, RobotModel):
            raise ValueError(f"plant must be a RobotModel or None, got {type(plant).__name__}")
        nv = robot.nv
        if robot.nq != nv:
            raise ValueError(f"robot must have nq == nv (revolute/prismatic joints only), got nq={robot.nq}, nv={nv}")
        if plant.nq != plant.nv or plant.nv != nv:
            raise ValueError(f"plant must have nq == nv == {nv} like robot, got nq={plant.nq}, nv={plant.nv}")
        self.robot = robot
        self.nv = nv
        self.kp = _per_joint(kp, "kp", nv)
        self.kd = _per_joint(kd, "kd", nv)
        self.rate = positive(rate, "rate")
        self.dt = 1.0 / self.rate
        self.substeps = count(substeps, "substeps")
        self.integrator = choice(integrator, "integrator", INTEGRATORS)
        self.payload = non_negative(payload, "payload")
        self.viscous_friction = _per_joint(viscous_friction, "viscous_friction", nv)
        self.noise_std = _per_joint(noise_std, "noise_std", nv)
        self.velocity_noise_std = (self.noise_std.copy() if velocity_noise_std is None
                                   else _per_joint(velocity_noise_std, "velocity_noise_std", nv))
        self.seed = seed
        self.rng = np.random.default_rng(seed)

        self._ctrl_model = robot.model
        self._plant_model = pin.Model(plant.model)
        self.payload_frame = robot.ee_frame if payload_frame is None else payload_frame
        if self.payload > 0:
            frame = self._plant_model.frames[plant.frame_id(self.payload_frame)]
            point_mass = pin.Inertia(self.payload, np.array(frame.placement.translation), np.zeros((3, 3)))
            self._plant_model.inertias[frame.parentJoint] = self._plant_model.inertias[frame.parentJoint] + point_mass
        self._plant_data = self._plant_model.createData()
        self.num_threads = count(num_threads, "num_threads")
        if not isinstance(exact_cancellation, bool):
            raise ValueError(f"exact_cancellation must be true or false, got {exact_cancellation!r}")
        # The plant is the controller's model exactly: no payload, no friction, no other plant model.
        self.exact_cancellation = exact_cancellation and plant is robot and self.payload == 0 \
            and not np.any(self.viscous_friction > 0)
        # Batched rnea / aba: one Data per thread; the pools copy the models, so the payload is added first.
        self._ctrl_pool = pin.ModelPool(self._ctrl_model, self.num_threads)
        self._plant_pool = pin.ModelPool(self._plant_model, self.num_threads)
        self._tau_max = np.array(plant.tau_max, dtype=float)
        self._q_lower = np.array(plant.q_lower, dtype=float)
        self._q_upper = np.array(plant.q_upper, dtype=float)
        self._v_max = np.array(plant.v_max, dtype=float)

    # ------------------------------------------------------------------------------------------------ public

    def run(self, t_ref, q_ref, qd_ref, qdd_ref, q0=None, qd0=None, output="reference", rngs=None):
        """Simulate tracking of a reference trajectory (or a batch of them).

        Parameters
        ----------
        t_ref : array_like, shape (N,)
            Strictly increasing reference times (s), spanning at least one control period.
        q_ref, qd_ref, qdd_ref : array_like, shape (N, nv) or (K, N, nv)
            Reference positions, velocities and accelerations; linearly interpolated to the control rate.  A
            batch of K references shares ``t_ref`` and is simulated in one pass (see "Batches" above).
        q0, qd0 : array_like, shape (nv,) or (K, nv), optional
            Initial plant state; default the first reference sample.
        output : {"reference", "control"}
            Report at the reference times (control-rate results linearly interpolated, or copied where the
            times coincide with control samples) or at the control times.
        rngs : sequence of numpy.random.Generator, optional
            One noise stream per rollout of the batch (default: the simulator's own for all).  Rollouts that
            belong to different learning runs stepped together keep the noise each run draws alone, so a
            run's results do not depend on which runs share its batch.

        Returns
        -------
        SimResult

        Raises
        ------
        ValueError
            Naming the argument and the expected shape, for wrong shapes, NaN or infinite values, or times
            that are not strictly increasing.
        """
        output = choice(output, "output", OUTPUTS)
        ref = self._checked_reference(t_ref, q_ref, qd_ref, qdd_ref)
        q0 = self._initial(q0, "q0", ref.q[:, 0], ref.batched)
        qd0 = self._initial(qd0, "qd0", ref.qd[:, 0], ref.batched)
        t_ctrl = self._control_times(ref.t)
        for k in range(ref.n_traj):
            self._check_friction_stability(q0[k], f"q0 of rollout {k}" if ref.batched else "q0")
        same = same_grid(ref.t, t_ctrl)
        ff = self._feedforward(ref, t_ctrl, same)
        noise_q, noise_v = self._draw_noise(t_ctrl.size, ref.n_traj, rngs)
        trace = Trace.starting_at(q0, qd0, t_ctrl.size)
        Stepper(self, ref.n_traj, noise_q, noise_v).run(ff, trace)
        del ff
        return self._result(ref, t_ctrl, trace, noise_q, noise_v, output, same)

    # ----------------------------------------------------------------------------------------------- private

    def _checked_reference(self, t_ref, q_ref, qd_ref, qdd_ref):
        """The reference as a :class:`_Reference` of (K, N, nv) arrays (K = 1 for a single trajectory)."""
        t_ref = increasing_times(t_ref, "t_ref")
        q_ref = self._reference(q_ref, "q_ref", t_ref.size)
        qd_ref = self._reference(qd_ref, "qd_ref", t_ref.size, like=q_ref)
        qdd_ref = self._reference(qdd_ref, "qdd_ref", t_ref.size, like=q_ref)
        batched = q_ref.ndim == 3
        if not batched:
            q_ref, qd_ref, qdd_ref = q_ref[None], qd_ref[None], qdd_ref[None]
        return _Reference(t_ref, q_ref, qd_ref, qdd_ref, batched)

    def _reference(self, value, name, n_ref, like=None):
        nv = self.nv
        arr = finite_array(value, name)
        if like is None:
            ok = arr.ndim in (2, 3) and arr.shape[-2:] == (n_ref, nv)
            expected = f"(N, nv) = ({n_ref}, {nv}) or (K, {n_ref}, {nv}), with N = len(t_ref)"
        else:
            ok = arr.shape == like.shape
            expected = f"{like.shape} like q_ref"
        if not ok:
            raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
        return arr

    def _initial(self, value, name, default, batched):
        if value is None:
            return default.copy()
        arr = finite_array(value, name)
        n_traj = default.shape[0]
        if arr.shape == (self.nv,):
            return np.broadcast_to(arr, default.shape).copy()
        if batched and arr.shape == default.shape:
            return arr.copy()
        expected = f"({self.nv},)" + (f" or ({n_traj}, {self.nv})" if batched else "")
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")

    def _check_friction_stability(self, q, where="q0"):
        """Friction is integrated explicitly: ``qdd`` contains ``-M^-1 B qd``, stable only for ``h lambda < 2``
        (semi-implicit Euler; 2.785 for RK4), lambda the largest eigenvalue of ``B^1/2 M^-1 B^1/2`` at ``q``.
        Light wrist links make this bite: on the WAM J7 (M77 = 3.8e-4 kg m^2 with armature) 1 N m s/rad is
        unstable at 1 kHz."""
        friction = self.viscous_friction
        if not np.any(friction > 0):
            return
        m_inv = pin.computeMinverse(self._plant_model, self._plant_data, q)
        m_inv = np.triu(m_inv) + np.triu(m_inv, 1).T
        root = np.sqrt(friction)
        lam = float(np.linalg.eigvalsh(root[:, None] * m_inv * root[None, :]).max())
        h = self.dt / self.substeps
        bound = 2.785 if self.integrator == "rk4" else 2.0
        if h * lam >= bound:
            need = int(math.ceil(self.dt * lam))
            raise ValueError(f"viscous_friction is too stiff for the integration step: h * lambda = {h * lam:.3g} "
                             f">= {bound} (lambda = {lam:.4g} 1/s, largest eigenvalue of B^1/2 M^-1 B^1/2 at {where}) "
                             f"would make the {self.integrator} integration unstable; use substeps >= {need}, a "
                             f"higher rate, or less friction on the light joints")

    def _control_times(self, t_ref):
        """The control grid ``t_ref[0] + k / rate`` over the reference's span."""
        n_ctrl = int(math.floor((t_ref[-1] - t_ref[0]) * self.rate + 1e-9)) + 1
        if n_ctrl < 2:
            raise ValueError(f"t_ref must span at least one control period ({self.dt} s), "
                             f"got {t_ref[-1] - t_ref[0]} s")
        return t_ref[0] + np.arange(n_ctrl) * self.dt

    def _feedforward(self, ref, t_ctrl, same):
        """The feedforward part of a_cmd, ``qdd_ref + Kd qd_ref + Kp q_ref``, on the control grid in the stepping's
        time-major layout (n_ctrl, K, nv).  It is linear in the reference, so it is formed on the reference grid
        and interpolated once."""
        ff_ref = np.multiply(self.kd, ref.qd)
        np.add(ref.qdd, ff_ref, out=ff_ref)
        ff_ref += self.kp * ref.q
        return resample(ref.t, np.ascontiguousarray(ff_ref.transpose(1, 0, 2)), t_ctrl, axis=0, same=same)

    def _draw_noise(self, n_ctrl, n_traj, rngs):
        """The measurement noise of positions and of velocities, (n_ctrl, K, nv) each or None where its standard
        deviation is 0: drawn for the rollouts in order, positions then velocities of rollout 0, then of rollout
        1, ... (exactly what K successive single runs draw; with ``rngs``, each from its own stream)."""
        nv = self.nv
        noisy_q, noisy_v = bool(np.any(self.noise_std > 0)), bool(np.any(self.velocity_noise_std > 0))
        noise_q = np.empty((n_ctrl, n_traj, nv)) if noisy_q else None
        noise_v = np.empty((n_ctrl, n_traj, nv)) if noisy_v else None
        if rngs is None:
            rngs = [self.rng] * n_traj
        elif len(rngs) != n_traj:
            raise ValueError(f"rngs must hold one numpy Generator per rollout ({n_traj}), got {len(rngs)}")
        for k, rng in enumerate(rngs):
            if noisy_q:
                noise_q[:, k] = rng.standard_normal((n_ctrl, nv)) * self.noise_std
            if noisy_v:
                noise_v[:, k] = rng.standard_normal((n_ctrl, nv)) * self.velocity_noise_std
        return noise_q, noise_v

    def _result(self, ref, t_ctrl, trace, noise_q, noise_v, output, same):
        """The :class:`SimResult` of a stepped ``trace``: the counts, the measurements (the true state plus the
        noise), on the ``output`` grid and back in the (K, M, nv) layout (without K for a single trajectory)."""
        sat = trace.tau_cmd != trace.effort
        fast = np.abs(trace.qd) > self._v_max
        counts = {
            "saturated": sat.any(axis=2).sum(axis=0),
            "limit_hits": trace.hits.any(axis=2).sum(axis=0),
            "saturated_per_joint": sat.sum(axis=0),
            "limit_hits_per_joint": trace.hits.sum(axis=0),
            "overspeed": fast.any(axis=2).sum(axis=0),
        }
        arrays = {"q": trace.q + noise_q if noise_q is not None else trace.q,
                  "qd": trace.qd + noise_v if noise_v is not None else trace.qd,
                  "qdd": trace.qdd, "effort": trace.effort, "q_true": trace.q, "qd_true": trace.qd}
        # Each result a new array of its own (q and q_true share no memory without noise).
        if output == "reference":
            arrays = {key: resample(t_ctrl, value.transpose(1, 0, 2), ref.t, same=same)
                      for key, value in arrays.items()}
            arrays["q_ref"], arrays["qd_ref"] = ref.q.copy(), ref.qd.copy()
            t_out = ref.t.copy()
        else:
            arrays = {key: value.transpose(1, 0, 2).copy() for key, value in arrays.items()}
            arrays["q_ref"], arrays["qd_ref"] = (resample(ref.t, ref.q, t_ctrl, same=same),
                                                 resample(ref.t, ref.qd, t_ctrl, same=same))
            t_out = t_ctrl
        if not ref.batched:
            arrays = {key: value[0] for key, value in arrays.items()}
            counts = {key: (int(value[0]) if value.ndim == 1 else value[0]) for key, value in counts.items()}
        return SimResult(t=t_out, **arrays, **counts, rate=self.rate, output=output)


@dataclass
class _Reference:
    """A checked reference: times (N,) and positions, velocities, accelerations (K, N, nv); ``batched`` False for
    a single trajectory given as (N, nv)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    batched: bool

    @property
    def n_traj(self):
        return self.q.shape[0]


def _per_joint(value, name, nv):
    arr = finite_array(value, name, ndim=(0, 1))
    if arr.ndim == 1 and arr.shape != (nv,):
        raise ValueError(f"{name} must be a scalar or have shape ({nv},), got {arr.shape}")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return np.broadcast_to(arr, (nv,)).astype(float)
