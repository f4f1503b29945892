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
from .model import RobotModel

INTEGRATORS = ("semi-implicit-euler", "rk4")
OUTPUTS = ("reference", "control")

_SNAP = 1e-9  # interpolation weights this close to 0 or 1 (in sample periods) are snapped: samples are copied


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
        nv = self.nv
        output = choice(output, "output", OUTPUTS)
        t_ref = increasing_times(t_ref, "t_ref")
        n_ref = t_ref.size
        q_ref = self._reference(q_ref, "q_ref", n_ref)
        batched = q_ref.ndim == 3
        qd_ref = self._reference(qd_ref, "qd_ref", n_ref, like=q_ref)
        qdd_ref = self._reference(qdd_ref, "qdd_ref", n_ref, like=q_ref)
        if not batched:
            q_ref, qd_ref, qdd_ref = q_ref[None], qd_ref[None], qdd_ref[None]
        n_traj = q_ref.shape[0]
        q0 = self._initial(q0, "q0", q_ref[:, 0], batched)
        qd0 = self._initial(qd0, "qd0", qd_ref[:, 0], batched)

        n_ctrl = int(math.floor((t_ref[-1] - t_ref[0]) * self.rate + 1e-9)) + 1
        if n_ctrl < 2:
            raise ValueError(f"t_ref must span at least one control period ({self.dt} s), "
                             f"got {t_ref[-1] - t_ref[0]} s")
        t_ctrl = t_ref[0] + np.arange(n_ctrl) * self.dt
        for k in range(n_traj):
            self._check_friction_stability(q0[k], f"q0 of rollout {k}" if batched else "q0")

        # The stepping works on time-major arrays (n_ctrl, K, nv): one control sample of the whole batch is a
        # contiguous (K, nv) block, whose transpose is the (nv, K) column-major matrix Pinocchio's batched
        # algorithms read and write in place.  The feedforward part of a_cmd, qdd_ref + Kd qd_ref + Kp q_ref, is
        # linear in the reference, so it is formed on the reference grid and interpolated once, into that layout.
        ff_ref = np.multiply(self.kd, qd_ref)
        np.add(qdd_ref, ff_ref, out=ff_ref)
        ff_ref += self.kp * q_ref
        ff = _resample(t_ref, np.ascontiguousarray(ff_ref.transpose(1, 0, 2)), t_ctrl, axis=0)
        del ff_ref

        # Noise: drawn for the rollouts in order, positions then velocities of rollout 0, then of rollout 1, ...
        # (exactly what K successive single runs draw; with ``rngs``, each from its own stream), before the
        # rollouts are stepped together.
        shape = (n_ctrl, n_traj, nv)
        noisy_q, noisy_v = bool(np.any(self.noise_std > 0)), bool(np.any(self.velocity_noise_std > 0))
        noise_q = np.empty(shape) if noisy_q else None
        noise_v = np.empty(shape) if noisy_v else None
        if rngs is None:
            rngs = [self.rng] * n_traj
        elif len(rngs) != n_traj:
            raise ValueError(f"rngs must hold one numpy Generator per rollout ({n_traj}), got {len(rngs)}")
        for k, rng in enumerate(rngs):
            if noisy_q:
                noise_q[:, k] = rng.standard_normal((n_ctrl, nv)) * self.noise_std
            if noisy_v:
                noise_v[:, k] = rng.standard_normal((n_ctrl, nv)) * self.velocity_noise_std

        out = {key: np.empty(shape) for key in ("q_true", "qd_true", "qdd", "tau_cmd", "effort")}
        hits = np.zeros(shape, dtype=bool)
        out["q_true"][0] = q0
        out["qd_true"][0] = qd0
        self._simulate(ff, noise_q, noise_v, out["q_true"], out["qd_true"], out["qdd"], out["tau_cmd"],
                       out["effort"], hits)
        del ff

        sat = out["tau_cmd"] != out["effort"]
        fast = np.abs(out["qd_true"]) > self._v_max
        counts = {
            "saturated": sat.any(axis=2).sum(axis=0),
            "limit_hits": hits.any(axis=2).sum(axis=0),
            "saturated_per_joint": sat.sum(axis=0),
            "limit_hits_per_joint": hits.sum(axis=0),
            "overspeed": fast.any(axis=2).sum(axis=0),
        }
        q_meas = out["q_true"] + noise_q if noisy_q else out["q_true"]
        qd_meas = out["qd_true"] + noise_v if noisy_v else out["qd_true"]
        arrays = {"q": q_meas, "qd": qd_meas, "qdd": out["qdd"], "effort": out["effort"],
                  "q_true": out["q_true"], "qd_true": out["qd_true"]}
        # Back to (K, M, nv), each result a new array of its own (q and q_true share no memory without noise).
        if output == "reference":
            arrays = {key: _resample(t_ctrl, value.transpose(1, 0, 2), t_ref) for key, value in arrays.items()}
            arrays["q_ref"], arrays["qd_ref"] = q_ref.copy(), qd_ref.copy()
            t_out = t_ref.copy()
        else:
            arrays = {key: value.transpose(1, 0, 2).copy() for key, value in arrays.items()}
            arrays["q_ref"], arrays["qd_ref"] = _resample(t_ref, q_ref, t_ctrl), _resample(t_ref, qd_ref, t_ctrl)
            t_out = t_ctrl
        if not batched:
            arrays = {key: value[0] for key, value in arrays.items()}
            counts = {key: (int(value[0]) if value.ndim == 1 else value[0]) for key, value in counts.items()}
        return SimResult(t=t_out, **arrays, **counts, rate=self.rate, output=output)

    # ----------------------------------------------------------------------------------------------- private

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

    def _simulate(self, ff, noise_q, noise_v, Q, V, A, TAU, EFF, HITS):
        """All K rollouts of a batch, stepped together.  Arrays are time-major, shape (n, K, nv): ``ff`` the
        feedforward ``qdd_ref + Kd qd_ref + Kp q_ref``, ``noise_q``/``noise_v`` the measurement noise (or None);
        fills Q, V (true state; sample 0 holds the initial state), A, TAU (commanded torque), EFF (applied
        torque) and HITS (joints clamped at that sample).  Per step: one batched ``rnea`` for the controller,
        one batched ``aba`` per plant evaluation, and a fixed number of numpy operations on (K, nv) blocks."""
        n, n_traj, nv = Q.shape
        rnea, aba, threads = pin.rneaInParallel, pin.abaInParallel, self.num_threads
        ctrl, plant = self._ctrl_pool, self._plant_pool
        has_friction = bool(np.any(self.viscous_friction > 0))
        sub = self.substeps
        h = self.dt / sub
        rk4 = self.integrator == "rk4"
        fast = sub == 1 and not rk4
        # qdd = a_cmd wherever nothing saturates (see "Exact cancellation"): the plant state is what rnea saw
        cancel = fast and self.exact_cancellation and noise_q is None and noise_v is None and not has_friction
        clipped = np.empty((n_traj, nv), dtype=bool) if cancel else None

        # Every constant is spread to the (K, nv) block shape once: a numpy ufunc on equal shapes costs about half
        # of one that broadcasts a (nv,) operand, and the values (so the results) are the same.
        def block(x):
            return np.ascontiguousarray(np.broadcast_to(x, (n_traj, nv)), dtype=float)

        kp, kd, hi, friction = block(self.kp), block(self.kd), block(self._tau_max), block(self.viscous_friction)
        lo, step = -hi, block(h)
        limits = block(self._q_lower), block(self._q_upper)
        # (nv, K) column-major views of every (K, nv) block, made once: indexing them costs no transposes.
        Qt, Vt, At, TAUt = (x.transpose(0, 2, 1) for x in (Q, V, A, TAU))
        qm = np.empty((n_traj, nv)) if noise_q is not None else None
        vm = np.empty((n_traj, nv)) if noise_v is not None else None
        a_cmd = np.empty((n_traj, nv))
        tmp = np.empty((n_traj, nv))
        tau_p = np.empty((n_traj, nv)) if has_friction else None  # plant torque: effort - B qd
        a_cmd_t = a_cmd.T
        qm_t = qm.T if qm is not None else None
        vm_t = vm.T if vm is not None else None
        tau_p_t = tau_p.T if has_friction else None
        outside = np.empty((2, n_traj, nv), dtype=bool)  # [below q_lower, above q_upper]
        below, above = outside[0], outside[1]
        for k in range(n):
            q, v = Q[k], V[k]
            if noise_q is None:
                qm_k, qm_kt = q, Qt[k]
            else:
                np.add(q, noise_q[k], out=qm)
                qm_k, qm_kt = qm, qm_t
            if noise_v is None:
                vm_k, vm_kt = v, Vt[k]
            else:
                np.add(v, noise_v[k], out=vm)
                vm_k, vm_kt = vm, vm_t
            # a_cmd = ff - Kd qd_m - Kp q_m ;  tau = rnea(q_m, qd_m, a_cmd) ;  effort = clip(tau)
            np.multiply(kd, vm_k, out=tmp)
            np.subtract(ff[k], tmp, out=a_cmd)
            np.multiply(kp, qm_k, out=tmp)
            np.subtract(a_cmd, tmp, out=a_cmd)
            rnea(threads, ctrl, qm_kt, vm_kt, a_cmd_t, TAUt[k])
            eff = EFF[k]
            np.minimum(TAU[k], hi, out=eff)
            np.maximum(eff, lo, out=eff)
            if has_friction:
                np.multiply(friction, v, out=tmp)
                np.subtract(eff, tmp, out=tau_p)
                tau_t = tau_p_t
            else:
                tau_t = eff.T
            if cancel and not np.count_nonzero(np.not_equal(eff, TAU[k], out=clipped)):
                np.copyto(A[k], a_cmd)
            elif k == n - 1 or fast:
                aba(threads, plant, Qt[k], Vt[k], tau_t, At[k])
                if cancel:       # the rollouts that did not saturate take a_cmd, as each would alone
                    free = ~clipped.any(axis=1)
                    A[k][free] = a_cmd[free]
            if k == n - 1:
                break
            qn, vn = Q[k + 1], V[k + 1]
            if fast:  # semi-implicit Euler, one substep: qd' = qd + h qdd ;  q' = q + h qd'
                np.multiply(A[k], step, out=vn)
                np.add(v, vn, out=vn)
                np.multiply(vn, step, out=qn)
                np.add(q, qn, out=qn)
                _clamp(qn, vn, limits, outside, below, above, HITS[k + 1])
                continue
            qn[...] = q
            vn[...] = v
            for s in range(sub):
                if s > 0 and has_friction:
                    np.multiply(friction, vn, out=tmp)
                    np.subtract(eff, tmp, out=tau_p)
                if rk4:
                    a1 = self._rk4_step(qn, vn, eff, h, friction, has_friction)
                    if s == 0:
                        A[k] = a1
                else:
                    a = A[k] if s == 0 else tmp
                    aba(threads, plant, qn.T, vn.T, tau_t, a.T)
                    vn += h * a
                    qn += h * vn
                _clamp(qn, vn, limits, outside, below, above, HITS[k + 1])

    def _rk4_step(self, q, v, eff, h, friction, has_friction):
        """Classical RK4 over one substep with the torque held, for a (K, nv) batch; updates q, v in place and
        returns qdd(q, v) of the first stage."""
        aba, threads, plant = pin.abaInParallel, self.num_threads, self._plant_pool

        def acc(qq, vv):
            tau = eff - friction * vv if has_friction else eff
            return aba(threads, plant, qq.T, vv.T, tau.T).T

        a1 = acc(q, v)
        v2 = v + 0.5 * h * a1
        a2 = acc(q + 0.5 * h * v, v2)
        v3 = v + 0.5 * h * a2
        a3 = acc(q + 0.5 * h * v2, v3)
        v4 = v + h * a3
        a4 = acc(q + h * v3, v4)
        q += (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return a1


def _clamp(q, v, limits, outside, below, above, hits):
    """Joint limits on a (K, nv) state, in place: clamp ``q`` to ``limits = (lower, upper)``, zero the velocity of
    a clamped joint where it points out of the range, mark the clamped joints in ``hits``.  ``below`` and
    ``above`` are the two halves of the boolean scratch array ``outside``, so one count decides whether anything
    needs doing.  A rollout inside its limits is untouched, so each rollout is treated as if it ran alone."""
    lower, upper = limits
    np.less(q, lower, out=below)
    np.greater(q, upper, out=above)
    if not np.count_nonzero(outside):
        return
    np.clip(q, lower, upper, out=q)
    v[below & (v < 0)] = 0.0
    v[above & (v > 0)] = 0.0
    hits |= below
    hits |= above


def _per_joint(value, name, nv):
    arr = finite_array(value, name, ndim=(0, 1))
    if arr.ndim == 1 and arr.shape != (nv,):
        raise ValueError(f"{name} must be a scalar or have shape ({nv},), got {arr.shape}")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return np.broadcast_to(arr, (nv,)).astype(float)


def _resample(t_src, y, t_dst, axis=1):
    """Linear interpolation of ``y`` along ``axis`` (1: shape (K, len(t_src), nv); 0: (len(t_src), K, nv)) at
    ``t_dst``, holding the end values; always a new C-ordered array.

    Where a destination time coincides with a source sample (to ``_SNAP`` of a sample period) the sample is
    copied exactly; when all of them do (decimation), nothing is computed.
    """
    idx = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, t_src.size - 2)
    w = np.clip((t_dst - t_src[idx]) / (t_src[idx + 1] - t_src[idx]), 0.0, 1.0)
    w[w < _SNAP] = 0.0
    w[w > 1.0 - _SNAP] = 1.0
    if np.all((w == 0.0) | (w == 1.0)):
        take = np.where(w == 1.0, idx + 1, idx)
        return np.ascontiguousarray(y[take] if axis == 0 else y[:, take])
    # y0 (1 - w) + y1 w, computed in place in the gathered arrays (fresh temporaries of this size cost more
    # than the arithmetic)
    if axis == 0:
        w = w[:, None, None]
        first, second = y[idx], y[idx + 1]
    else:
        w = w[:, None]
        first, second = y[:, idx], y[:, idx + 1]
    first *= 1.0 - w
    second *= w
    first += second
    return np.ascontiguousarray(first)
