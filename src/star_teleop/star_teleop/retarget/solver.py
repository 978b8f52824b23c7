"""Orientation-aware DexPilot retargeting: human fingertip poses -> 10 robot hand joint angles.

Per frame it minimises, over the actuated joints ``q`` within their limits,

    E(q) = DexPilot vector loss (dexpilot.py)
         + g sum_f w_f (|z_f(q) - z*_f|^2 + |x_f(q) - x*_f|^2)   orientation of fingertip f
         + lambda |q - q_prev|^2                                    temporal regularizer

where ``z``/``x`` are the fingertip frame's finger axis and pad normal (robot from FK, ``*`` from
the glove). The orientation is bought only where it costs little position: the gate g <= 1 is
chosen so that the orientation raises the vector loss by at most ``orientation_price`` of it (the
rise predicted from the Gauss-Newton model: ``d^T H_p d / 2`` for the solution's move ``d``), so a
thumb that cannot match both the tip and its direction gives up the direction, not the grasp.
The solver is a damped Gauss-Newton (Levenberg-Marquardt) on this small problem: analytic
pinocchio frame Jacobians through the passive-joint coupling, Huber handled by iteratively
reweighted least squares (the gate is set once per frame, at its start point), box limits by
an active set plus projection, a warm start extrapolated from the last two frames, and a bound
on both iterations and time per frame. The first frame after a reset (no warm start) starts
from the best of a few start poses, without the temporal pull towards an arbitrary previous
pose, first with the orientation ungated (it picks the thumb's basin) and then gated from
there, with ``cold_start_iterations`` and ``cold_start_time_s``. Tracked
fingertips that jump are held or slowed at the input (:mod:`.glitches`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import eigenpy
import numpy as np

from star_msgs_py.errors import ShapeError, require_finite

from .dexpilot import (NUM_VECTORS, SELECTION, AutoCloseConfig, DexPilotTargets,
                       VectorWeights)
from .glitches import GlitchConfig, GlitchFilter
from .hand_kinematics import FINGERS, HandKinematics, cross_matrix_layout

_AXES = (2, 0)    # fingertip frame columns compared: z (along the finger), x (pad normal)
_MIN_DAMPING, _MAX_DAMPING = 1e-3, 1e3     # Marquardt damping, relative to diag(H)
_PIN_STIFFNESS = 1e9                        # diag(H) entries are ~1e-3..1


@dataclass(frozen=True)
class RetargetConfig:
    """Weights and solver bounds; ``config/teleop.yaml`` section ``retarget``."""

    huber_delta: float = 0.03
    vector_weights: VectorWeights = VectorWeights()
    orientation_weights: dict[str, float] = field(default_factory=lambda: {"thumb": 0.03})
    temporal_weight: float = 4e-3
    auto_close: AutoCloseConfig = AutoCloseConfig()
    low_pass_alpha: float | None = None
    max_iterations: int = 8
    max_solve_time_s: float = 0.003
    step_tolerance: float = 1e-2
    orientation_price: float | None = 0.015
    cold_start_iterations: int = 60
    cold_start_time_s: float = 0.03
    glitches: GlitchConfig = GlitchConfig()

    def __post_init__(self) -> None:
        unknown = set(self.orientation_weights) - set(FINGERS)
        if unknown:
            raise ValueError(f"orientation_weights names unknown fingers {sorted(unknown)}; "
                             f"fingers are {FINGERS}")
        if any(w < 0 for w in self.orientation_weights.values()):
            raise ValueError("orientation weights must be non-negative")
        if not self.temporal_weight > 0:
            raise ValueError("temporal_weight must be > 0 (it keeps the least squares well posed)")
        if self.low_pass_alpha is not None and not 0.0 < self.low_pass_alpha <= 1.0:
            raise ValueError(f"low_pass_alpha must be in (0, 1] or null, got {self.low_pass_alpha}")
        if self.max_iterations < 1 or self.huber_delta <= 0:
            raise ValueError("max_iterations must be >= 1 and huber_delta > 0")
        if self.cold_start_iterations < 1:
            raise ValueError("cold_start_iterations must be >= 1")
        if self.orientation_price is not None and not self.orientation_price >= 0:
            raise ValueError("orientation_price must be >= 0 or null (no bound)")


@dataclass
class SolveReport:
    """What the last solve did."""

    iterations: int = 0
    cost: float = float("nan")
    solve_time_s: float = 0.0
    converged: bool = False
    cold: bool = False                          # the first frame after a reset
    jumped: tuple[str, ...] = ()                # fingers whose input jumped (held or limited)
    largest_jump_m: float = 0.0                 # of those fingertips


class Retargeter:
    """Stateful retargeter of one hand: call :meth:`retarget` once per glove frame."""

    def __init__(self, kinematics: HandKinematics, config: RetargetConfig = RetargetConfig()):
        self.kin = kinematics
        self.config = config
        self.dexpilot = DexPilotTargets(config.vector_weights, config.auto_close)
        weights = np.array([config.orientation_weights.get(f, 0.0) for f in FINGERS])
        oriented = np.flatnonzero(weights > 0)
        # One orientation residual per (oriented finger, compared axis), 3 rows each.
        self._axis_finger = np.repeat(oriented, len(_AXES))
        axis_column = np.tile(_AXES, len(oriented))
        self._axis_index = (9 * self._axis_finger[:, None] + 3 * np.arange(3)[None, :]
                            + axis_column[:, None])       # into rotations.reshape(-1)
        self._axis_row_weight = np.repeat(2.0 * weights[self._axis_finger], 3)
        self._human_axes = np.zeros((len(self._axis_finger), 3))
        # d(R a)/dq = omega x (R a) = -[R a]x omega: the axes' cross-product matrices, negated,
        # on a block diagonal, times the rows of their fingers' angular Jacobians
        self._axis_cross = np.zeros((3 * len(self._axis_finger),) * 2)
        to, source, sign = cross_matrix_layout(self._axis_index, block_diagonal=True)
        self._axis_cross_to, self._axis_cross_from, self._axis_cross_sign = to, source, -sign
        self._axis_rows = (3 * self._axis_finger[:, None] + np.arange(3)).ravel()
        # Every residual's Jacobian rows: the 15 DexPilot vectors (x, y, z each), then the axes.
        self._vector_selection = np.kron(SELECTION, np.eye(3))            # (45, 15)
        rows = 3 * NUM_VECTORS + 3 * len(self._axis_finger)
        self._jacobian = np.zeros((rows, kinematics.num_joints))
        self._residual = np.zeros(rows)
        self._row_weight = np.zeros(rows)
        self._regularizer = 2.0 * config.temporal_weight * np.eye(kinematics.num_joints)
        self.q = kinematics.neutral.copy()        # last solution (warm start)
        self._q_before = self.q                   # the one before it
        self._filtered: np.ndarray | None = None
        self._damping = _MIN_DAMPING
        self._cold = True
        self._frame_gate: np.ndarray | None = None
        self._ungated = False
        span = kinematics.upper - kinematics.lower
        self._start_poses = [kinematics.lower + f * span for f in (0.15, 0.5, 0.85)]
        self.glitches = GlitchFilter(config.glitches)
        self.report = SolveReport()

    def reset(self, q: np.ndarray | None = None) -> None:
        """Forget the previous frame (warm start, projection state, filter, input history)."""
        self.q = self.kin.neutral.copy() if q is None else np.clip(q, self.kin.lower, self.kin.upper)
        self._q_before = self.q
        self.dexpilot.reset()
        self._filtered = None
        self._damping = _MIN_DAMPING
        self._cold = True
        self.glitches.reset()

    def retarget(self, tip_positions: np.ndarray, tip_rotations: np.ndarray | None = None
                 ) -> np.ndarray:
        """Joint angles (10,) for human fingertip positions (5, 3) [and rotations (5, 3, 3)]
        in the wrist frame; NaN/inf or a wrong shape raises and leaves the state untouched."""
        start = time.perf_counter()
        tip_positions = self._checked(tip_positions, (len(FINGERS), 3), "fingertip positions")
        use_orientation = tip_rotations is not None and len(self._axis_finger) > 0
        if use_orientation:
            tip_rotations = self._checked(tip_rotations, (len(FINGERS), 3, 3), "fingertip rotations")
        tip_positions, tip_rotations, held = self.glitches.filter(tip_positions, tip_rotations)
        if use_orientation:
            self._human_axes[:] = tip_rotations.reshape(-1)[self._axis_index]
        targets, weights = self.dexpilot.update(tip_positions)
        q = self._solve(targets, weights / NUM_VECTORS, use_orientation, start)
        self.report.jumped = tuple(FINGERS[i] for i in np.flatnonzero(held)) if held.any() else ()
        self.report.largest_jump_m = self.glitches.largest_jump_m
        self._q_before, self.q = self.q, q
        self._cold = False
        alpha = self.config.low_pass_alpha
        if alpha is None:
            return q.copy()
        self._filtered = q.copy() if self._filtered is None else self._filtered + alpha * (q - self._filtered)
        return self._filtered.copy()

    # -- solver ---------------------------------------------------------------------------------
    def _solve(self, targets: np.ndarray, vector_weights: np.ndarray, use_orientation: bool,
               start: float) -> np.ndarray:
        cfg, kin = self.config, self.kin
        # Cold, the orientation's full weight first picks the thumb's basin (gated from a far
        # start, position alone settled the thumb in the wrong one), then it is gated there.
        self._frame_gate, self._ungated = None, self._cold
        if self._cold:
            # No motion to extrapolate and no previous pose worth pulling towards: start from the
            # best of a few poses, with a larger budget, each step regularized towards the last
            # accepted iterate only (so the solution is not biased towards the start).
            best = None
            for q0 in (self.q, *self._start_poses):
                cost, hess, grad = self._linearize(q0, q0, targets, vector_weights, use_orientation)
                if best is None or cost < best[0]:
                    best = (cost, hess, grad, q0)
            cost, hess, grad, q = best
            q_prev, damping = q, _MIN_DAMPING
            max_iterations, max_time = cfg.cold_start_iterations, cfg.cold_start_time_s
        else:
            q_prev = self.q
            # Start where the hand is heading: the last solution plus its last motion.
            q = np.minimum(np.maximum(2.0 * q_prev - self._q_before, kin.lower), kin.upper)
            cost, hess, grad = self._linearize(q, q_prev, targets, vector_weights, use_orientation)
            damping = self._damping
            max_iterations, max_time = cfg.max_iterations, cfg.max_solve_time_s
        report = SolveReport(iterations=1, cost=cost, cold=self._cold)
        while True:
            q_new = np.minimum(np.maximum(q + self._box_step(q, hess, grad, damping), kin.lower),
                               kin.upper)
            step = q_new - q
            if float(np.abs(step).max()) < cfg.step_tolerance and damping < 1.0:
                q = q_new            # a small undamped step: Gauss-Newton's quadratic regime
                if self._ungated and use_orientation:
                    # Cold: the basin is found; now gate the orientation there and go on.
                    self._ungated, self._frame_gate = False, None
                    cost, hess, grad = self._linearize(q, q, targets, vector_weights, True)
                    q_prev = q
                    continue
                report.converged = True
                break
            if (report.iterations >= max_iterations
                    or time.perf_counter() - start > max_time):
                break
            new_cost, new_hess, new_grad = self._linearize(q_new, q_prev, targets, vector_weights,
                                                           use_orientation)
            report.iterations += 1
            # Levenberg-Marquardt: trust the model more or less by its gain ratio (actual over
            # predicted decrease); far from reachable targets Gauss-Newton overshoots.
            predicted = -float(grad @ step + 0.5 * step @ hess @ step)
            gain = (cost - new_cost) / predicted if predicted > 0 else -1.0
            if gain > 0:
                q, cost, hess, grad = q_new, new_cost, new_hess, new_grad
                if report.cold:     # proximal point: the pull is towards the last iterate only
                    dq = q - q_prev
                    reg = 2.0 * cfg.temporal_weight
                    cost -= 0.5 * reg * float(dq @ dq)
                    grad = grad - reg * dq
                    q_prev = q
            if gain < 0.25:
                damping = min(damping * 4.0, _MAX_DAMPING)
            elif gain > 0.75:
                damping = max(damping / 3.0, _MIN_DAMPING)
        self._damping = damping      # the next frame's landscape is much like this one's
        report.cost = cost
        report.solve_time_s = time.perf_counter() - start
        self.report = report
        return q

    def _linearize(self, q: np.ndarray, q_prev: np.ndarray, targets: np.ndarray,
                   vector_weights: np.ndarray, use_orientation: bool
                   ) -> tuple[float, np.ndarray, np.ndarray]:
        """Cost, Gauss-Newton Hessian and gradient of E at ``q``.

        One weighted least-squares system of every residual: the 15 DexPilot vectors ``S P(q) -
        T`` (Jacobian ``(S (x) I3) A`` from the fingertip Jacobians ``A``, weights the Huber
        IRLS ones) and the oriented fingertips' axis differences (weights gated), so the normal
        equations ``J^T W J`` and ``J^T W r`` are two products, whatever is oriented.
        """
        positions, rotations, linear, angular = self.kin.forward_with_jacobians(q)
        delta, v = self.config.huber_delta, 3 * NUM_VECTORS
        residual = SELECTION @ positions - targets                         # (15, 3)
        distance = np.sqrt(np.einsum("ij,ij->i", residual, residual))
        clipped = np.minimum(distance, delta)
        cost = float(vector_weights @ (clipped * (distance - 0.5 * clipped))) / delta
        self._residual[:v] = residual.ravel()
        self._row_weight[:v] = np.repeat(vector_weights / np.maximum(distance, delta), 3)
        np.matmul(self._vector_selection, linear.reshape(v // 3, -1), out=self._jacobian[:v])
        if use_orientation:
            robot_axes = rotations.reshape(-1)
            diff = robot_axes[self._axis_index] - self._human_axes          # (m, 3)
            self._axis_cross.flat[self._axis_cross_to] = (self._axis_cross_sign
                                                          * robot_axes[self._axis_cross_from])
            np.matmul(self._axis_cross, angular.reshape(-1, angular.shape[2])[self._axis_rows],
                      out=self._jacobian[v:])
            # The gate, set at the frame's start point and held for the frame (re-gating every
            # iteration tripled the iterations per frame); cold: full weight, see _solve
            gating = self._frame_gate is None
            if gating:
                self._frame_gate = self._axis_row_weight
                gating = not self._ungated and self.config.orientation_price is not None
            self._residual[v:] = diff.ravel()
            self._row_weight[v:] = self._frame_gate
            rows = slice(None)
        else:
            gating, rows = False, slice(0, v)
        # Gauss-Newton on every residual at once (Huber by its IRLS weights)
        jacobian, weighted = self._jacobian[rows], self._jacobian[rows] * self._row_weight[rows, None]
        hess = jacobian.T @ weighted + self._regularizer
        grad = weighted.T @ self._residual[rows]
        if gating:
            hess, grad = self._price_gate(cost, hess, grad, v, weighted[v:])
        if use_orientation:
            cost += 0.5 * float(self._frame_gate @ (self._residual[v:] ** 2))
        dq = q - q_prev
        reg = 2.0 * self.config.temporal_weight
        cost += 0.5 * reg * float(dq @ dq)
        grad += reg * dq
        return cost, hess, grad

    def _price_gate(self, position_cost: float, hess: np.ndarray, grad: np.ndarray, v: int,
                    weighted_axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scale the orientation weight (``_frame_gate``) to what the position can afford, and
        the full-weight ``hess``, ``grad`` with it: the orientation moves the solution by
        ``d = -H^-1 g_o``, which raises the vector loss by about ``d^T H_p d / 2``
        (``H_p = H - H_o``); the rise may be ``orientation_price`` of that loss. It grows with
        the weight squared, so the weight is scaled by the root of the ratio."""
        axes = self._jacobian[v:]
        grad_axes = weighted_axes.T @ self._residual[v:]
        move = eigenpy.LLT(hess).solve(-grad_axes)
        # d^T H_o d without forming H_o = A^T W A: (A d) . (W A d)
        rise = 0.5 * float(move @ hess @ move - (axes @ move) @ (weighted_axes @ move))
        budget = self.config.orientation_price * position_cost
        if rise <= budget:
            return hess, grad
        scale = float(np.sqrt(budget / rise))
        self._frame_gate = self._frame_gate * scale
        return (hess - (1.0 - scale) * (axes.T @ weighted_axes),
                grad - (1.0 - scale) * grad_axes)

    def _box_step(self, q: np.ndarray, hess: np.ndarray, grad: np.ndarray, damping: float
                  ) -> np.ndarray:
        """Damped Newton step; joints on a limit that the gradient pushes outward stay put
        (their row gets a stiff diagonal and no gradient, which decouples them)."""
        system = hess.copy()
        diagonal = system.ravel()[::system.shape[0] + 1]        # a view: Marquardt damping
        diagonal *= 1.0 + damping
        pinned = np.where(grad > 0, q <= self.kin.lower, q >= self.kin.upper)
        any_pinned = pinned.any()
        if any_pinned:
            diagonal[pinned] += _PIN_STIFFNESS
            grad = np.where(pinned, 0.0, grad)
        factor = eigenpy.LLT(system)
        if factor.info() != eigenpy.ComputationInfo.Success:
            return np.zeros_like(grad)
        step = factor.solve(-grad)
        return np.where(pinned, 0.0, step) if any_pinned else step   # stay exactly on the limit

    @staticmethod
    def _checked(array: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
        array = np.asarray(array, dtype=np.float64)
        if array.shape != shape:
            raise ShapeError(f"{what} must have shape {shape}, got {array.shape}")
        if not np.isfinite(array).all():
            require_finite(array, what)       # raises, naming the bad entries
        return array

