"""ZMP preview control of the cart-table (linear inverted pendulum) model: the COM generator Φ of
eq (33) for walking (section V-E), after Kajita et al. 2003, "Biped walking pattern generation by
using preview control of zero-moment point", with the integral-action servo of Katayama et al. 1985.

Cart-table model, per horizontal axis (x and y are independent and share the gains), sample time
Δt [s], COM height z_c [m], gravity g [m/s²]:

    X_{k+1} = A X_k + B u_k,        X = (x, ẋ, ẍ) [m, m/s, m/s²],   u = jerk [m/s³]
    p_k     = C X_k = x_k - (z_c/g) ẍ_k                               ZMP [m]

    A = [[1, Δt, Δt²/2], [0, 1, Δt], [0, 0, 1]],   B = (Δt³/6, Δt²/2, Δt),   C = (1, 0, -z_c/g)

Preview control law (Kajita 2003 eq (14)) with e_i = p_i - p_ref(i) the ZMP error:

    u_k = -G_i Σ_{i=0}^{k} e_i - G_x X_k - Σ_{j=1}^{N} G_p(j) p_ref(k+j)

The gains minimise J = Σ Q_e e² + R Δu² for the augmented (incremental) system of Katayama,

    X̃ = (e, ΔX),  Ã = [[1, C A], [0, A]],  B̃ = (C B, B),  Q̃ = diag(Q_e, 0, 0, 0),

with P the stabilising solution of the discrete algebraic Riccati equation (DARE):
    K = (R + B̃ᵀ P B̃)⁻¹ B̃ᵀ P Ã = (G_i, G_x),    Ã_c = Ã - B̃ K,
    G_p(1) = -G_i,   G_p(j) = (R + B̃ᵀ P B̃)⁻¹ B̃ᵀ (Ã_cᵀ)^{j-1} (-Ã_cᵀ P Ĩ),   Ĩ = (1, 0, 0, 0).

This module runs the law in its incremental form, the optimal LQ law of the augmented system,

    u_k = u_{k-1} + Δu_k,   Δu_k = -G_i e_k - G_x (X_k - X_{k-1}) - Σ_{j=1}^{N} G_p(j) (p_ref(k+j) - p_ref(k+j-1)),

whose running sum is the summed law above (the integral action Σe lives in u). It is identical to
Kajita's form started at rest at the origin, but needs no integrator bookkeeping: it is invariant to
a shift of the world origin, and it (re)starts "bumplessly" from any measured COM state X_0 with the
previous jerk u_{-1} (default 0) and X_{-1} = A⁻¹(X_0 - B u_{-1}). (Kajita's summed form with a zero
integrator, started away from the origin or with a step already in view, jerks: 9 cm of
instantaneous ZMP error at Δt = 0.01 s for a 9 cm ZMP shift 1 s ahead.) Truncating the preview after
N = horizon/Δt samples amounts to holding the reference at p_ref(k+N) beyond the horizon.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import compiled_core
from dbfc_gym.spatial import GRAVITY
from dbfc_gym.validation import positive

CLOCK_SLACK = 1e-6
"""Slack on event and sample times [s]: the simulation clock accumulates 2 ms steps in floating
point."""


class CartTableState(NamedTuple):
    """Horizontal COM state of the cart-table model, columns (x, y).

    Attributes:
        position: COM position (x, y) [m].
        velocity: COM velocity [m/s].
        acceleration: COM acceleration [m/s²].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class PreviewStep(NamedTuple):
    """One step of the preview controller: the state at the next sample k+1.

    Attributes:
        position, velocity, acceleration: COM state X_{k+1} (x, y) [m, m/s, m/s²].
        zmp: ZMP p_{k+1} = C X_{k+1} of the cart-table model (x, y) [m].
        jerk: the input u_k applied over the sample (x, y) [m/s³].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    zmp: np.ndarray
    jerk: np.ndarray


class PreviewTrajectory(NamedTuple):
    """A rolled-out COM trajectory C(t) of eq (33), sampled at t_k = t_0 + k Δt, k = 0..K-1.

    Attributes:
        time: sample times (K,) [s] (t_0 = 0 unless given).
        position, velocity, acceleration: COM state (K, 2) [m, m/s, m/s²]; row 0 is the initial state.
        zmp: cart-table ZMP p_k (K, 2) [m].
        zmp_reference: the reference p_ref(k) it tracked (K, 2) [m].
        jerk: input u_k applied from t_k to t_{k+1} (K, 2) [m/s³].
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    zmp: np.ndarray
    zmp_reference: np.ndarray
    jerk: np.ndarray


class PreviewController:
    """Kajita's ZMP preview controller for both horizontal axes of a LIPM at height ``com_height``.

    The gains are computed once here (one 4 x 4 DARE and N preview gains); :meth:`step` and
    :meth:`rollout` are then cheap. The controller holds the cart-table state X (3 x 2: rows x, ẋ, ẍ;
    columns the x and y axes), the previous state X_{k-1} and the previous jerk u_{k-1} (the integral
    action); :meth:`reset` re-initialises them from a measured COM state (e.g. after a disturbance).
    Starts at rest at the origin.

    Args:
        com_height: z_c, COM height above the ground (the table height) [m].
        dt: sample time Δt [s].
        horizon: preview horizon [s]; N = round(horizon/Δt) preview samples.
        q_e: weight Q_e of the ZMP error in the cost [1/m²].
        r: weight R of the jerk increment in the cost [s⁶/m²].
        gravity: g [m/s²].
    """

    def __init__(
        self,
        com_height: float,
        dt: float = 0.01,
        horizon: float = 1.6,
        q_e: float = 1.0,
        r: float = 1e-6,
        gravity: float = GRAVITY,
    ) -> None:
        self.com_height = positive(com_height, "com_height")
        self.dt = positive(dt, "dt")
        self.horizon = positive(horizon, "horizon")
        self.q_e = positive(q_e, "q_e")
        self.r = positive(r, "r")
        self.gravity = positive(gravity, "gravity")
        self.n_preview: int = round(self.horizon / self.dt)
        """N, the number of preview samples [-]."""
        if self.n_preview < 1:
            raise ConfigurationError(f"horizon {horizon} s must span at least one sample of dt {dt} s")
        self.omega: float = float(np.sqrt(self.gravity / self.com_height))
        """LIPM natural frequency ω = sqrt(g/z_c) [1/s]."""

        dt = self.dt
        self.A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        """Cart-table state matrix A [-, s, s²]."""
        self.B = np.array([dt**3 / 6.0, 0.5 * dt * dt, dt])
        """Cart-table input vector B [s³, s², s]."""
        self.C = np.array([1.0, 0.0, -self.com_height / self.gravity])
        """ZMP output row C = (1, 0, -z_c/g) [-, -, s²]."""

        (
            self.gain_integral,
            self.gain_state,
            self.gain_preview,
            self.riccati,
        ) = _preview_gains(self.A, self.B, self.C, self.q_e, self.r, self.n_preview)
        # gain_integral G_i [1/s³], gain_state G_x (3,) [1/s³, 1/s², 1/s], gain_preview G_p (N,)
        # [1/s³] (G_p[j-1] is G_p(j)), riccati P: the 4 x 4 DARE solution of the augmented system.
        self._A_inv = np.linalg.inv(self.A)
        self._kernel = self._compiled_kernel()
        self._X = np.zeros((3, 2))
        self._X_prev = np.zeros((3, 2))
        self._jerk = np.zeros(2)

    def _compiled_kernel(self) -> object | None:
        """``dbfc_native``'s PreviewKernel holding these gains, or None without the module."""
        core = compiled_core()
        if core is None:
            return None
        return core.PreviewKernel(self.A, self.B, self.C, self.gain_integral, self.gain_state, self.gain_preview)

    def __getstate__(self) -> dict:  # copy / pickle: the compiled kernel is rebuilt from the gains
        return {**self.__dict__, "_kernel": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._kernel = self._compiled_kernel()

    # ----------------------------------------------------------------------------------- state
    @property
    def state(self) -> CartTableState:
        """The current cart-table state X_k (copies)."""
        return CartTableState(self._X[0].copy(), self._X[1].copy(), self._X[2].copy())

    @property
    def zmp(self) -> np.ndarray:
        """ZMP p_k = C X_k of the current state (x, y) [m]."""
        return self.C @ self._X

    @property
    def jerk(self) -> np.ndarray:
        """The last input u_{k-1} (x, y) [m/s³] (after :meth:`reset`: the assumed previous jerk)."""
        return self._jerk.copy()

    def reset(
        self,
        position: np.ndarray,
        velocity: np.ndarray = (0.0, 0.0),
        acceleration: np.ndarray = (0.0, 0.0),
        jerk: np.ndarray = (0.0, 0.0),
    ) -> None:
        """Start from a measured horizontal COM state (e.g. after a disturbance); the integral action
        restarts from the previous jerk ``jerk`` (see the module docstring).

        Args:
            position: COM (x, y) [m] (a 3-vector is accepted and its z ignored).
            velocity: COM velocity (x, y) [m/s].
            acceleration: COM acceleration (x, y) [m/s²]; zero puts the model's ZMP under the COM.
            jerk: the jerk u_{-1} applied before [m/s³].
        """
        self._X = np.stack(
            [
                _planar(position, "position"),
                _planar(velocity, "velocity"),
                _planar(acceleration, "acceleration"),
            ]
        )
        self._jerk = _planar(jerk, "jerk")
        self._X_prev = self._A_inv @ (self._X - np.outer(self.B, self._jerk))

    def capture_point(self) -> np.ndarray:
        """LIPM capture point ξ = x + ẋ/ω of the current state (x, y) [m]."""
        return self._X[0] + self._X[1] / self.omega

    # --------------------------------------------------------------------------------- control
    def step(self, zmp_reference: np.ndarray) -> PreviewStep:
        """Advance the controller one sample Δt and return the state at k+1.

        Args:
            zmp_reference: (M, 2) ZMP references [m]: row 0 is p_ref(k) at the current sample, rows
                1..N the preview p_ref(k+1)..p_ref(k+N). Fewer than N+1 rows (M >= 1) are padded
                with the last row (the reference is held), extra rows are ignored.
        """
        ref = self._window(zmp_reference)
        X = self._X
        du = (
            -self.gain_integral * (self.C @ X - ref[0])
            - self.gain_state @ (X - self._X_prev)
            - self.gain_preview @ np.diff(ref, axis=0)
        )
        u = self._jerk + du
        self._X_prev, self._X, self._jerk = X, self.A @ X + np.outer(self.B, u), u
        X = self._X
        return PreviewStep(X[0].copy(), X[1].copy(), X[2].copy(), self.C @ X, u.copy())

    def step_along(self, plan, t: float) -> np.ndarray:
        """:meth:`step` on ``plan``'s reference from ``t`` [s], ``plan.zmp_reference(t, N + 1, Δt)``
        (a :class:`~dbfc_gym.walking.footsteps.FootstepPlan`), returning only the jerk u_k
        (x, y) [m/s³]. Compiled where ``dbfc_native`` loads (the walker steps every preview sample):
        the reference interpolated from ``plan.zmp_breakpoints()`` as np.interp does, the same
        numbers as :meth:`step` to round-off in the sum over the horizon."""
        if self._kernel is None:
            return self.step(plan.zmp_reference(t, self.n_preview + 1, self.dt)).jerk
        times, points = plan.zmp_breakpoints()
        X, u = self._kernel.step(points, times, t, self.dt, self._X, self._X_prev, self._jerk)
        self._X_prev, self._X, self._jerk = self._X, X, u
        return u.copy()

    def rollout(self, zmp_reference: np.ndarray, start_time: float = 0.0, advance: bool = False) -> PreviewTrajectory:
        """Roll the controller out over a whole ZMP reference: the COM trajectory C(t) of eq (33).

        Starts from the current state (sample 0) and tracks ``zmp_reference[k]`` at sample k; past
        its end the reference is held at its last row.

        Args:
            zmp_reference: (K, 2) references p_ref(k), k = 0..K-1 [m].
            start_time: t_0 of sample 0 [s] (only labels ``time``).
            advance: if True the controller's state ends at sample K (as K calls of :meth:`step`);
                by default the rollout is a plan and leaves the state untouched.
        """
        ref = _reference(zmp_reference)
        K = len(ref)
        N = self.n_preview
        padded = np.concatenate([ref, np.repeat(ref[-1:], N, axis=0)])
        # Preview term Σ_j G_p(j) Δp_ref(k+j) for every k at once: (K, 2).
        windows = np.lib.stride_tricks.sliding_window_view(np.diff(padded, axis=0), N, axis=0)[:K]
        preview = windows @ self.gain_preview
        X, X_prev, u = self._X.copy(), self._X_prev.copy(), self._jerk.copy()
        states = np.empty((K, 3, 2))
        jerk = np.empty((K, 2))
        gi, gx, A, B, C = self.gain_integral, self.gain_state, self.A, self.B, self.C
        for k in range(K):
            states[k] = X
            u = u - gi * (C @ X - ref[k]) - gx @ (X - X_prev) - preview[k]
            jerk[k] = u
            X_prev, X = X, A @ X + np.outer(B, u)
        if advance:
            self._X, self._X_prev, self._jerk = X, X_prev, u.copy()
        zmp = np.einsum("i,kij->kj", C, states)
        time = start_time + self.dt * np.arange(K)
        return PreviewTrajectory(time, states[:, 0], states[:, 1], states[:, 2], zmp, ref, jerk)

    def _window(self, zmp_reference: np.ndarray) -> np.ndarray:
        ref = _reference(zmp_reference)
        n = self.n_preview + 1
        if len(ref) >= n:
            return ref[:n]
        return np.concatenate([ref, np.repeat(ref[-1:], n - len(ref), axis=0)])


def _preview_gains(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, q_e: float, r: float, n: int
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(G_i, G_x (3,), G_p (n,), P (4 x 4)) of the augmented system, see the module docstring."""
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate([[C @ B], B])[:, None]
    Q = np.zeros((4, 4))
    Q[0, 0] = q_e
    R = np.array([[r]])
    try:
        P = scipy.linalg.solve_discrete_are(At, Bt, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigurationError(f"the preview Riccati equation has no stabilising solution: {exc}") from exc
    # Row k_row = (R + B̃ᵀPB̃)⁻¹ B̃ᵀ: K = k_row P Ã and G_p(j) = k_row X_j.
    k_row = Bt[:, 0] / float(r + Bt[:, 0] @ P @ Bt[:, 0])
    K = k_row @ P @ At
    gain_integral = float(K[0])
    gain_state = K[1:].copy()
    Ac_T = (At - Bt @ K[None, :]).T
    gains = np.empty(n)
    gains[0] = -gain_integral
    X = -Ac_T @ P[:, 0]
    for j in range(1, n):
        gains[j] = k_row @ X
        X = Ac_T @ X
    return gain_integral, gain_state, gains, P


def _planar(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape not in ((2,), (3,)) or not np.isfinite(arr).all():
        raise InvalidCommandError(f"{name} must be a finite 2-vector (x, y), got {value!r}")
    return arr[:2].copy()


def _reference(zmp_reference: object) -> np.ndarray:
    ref = np.asarray(zmp_reference, dtype=float)
    if ref.ndim != 2 or ref.shape[1] != 2 or len(ref) < 1:
        raise InvalidCommandError(f"the ZMP reference must have shape (M >= 1, 2), got {ref.shape}")
    if not np.isfinite(ref).all():
        raise InvalidCommandError("the ZMP reference must be finite")
    return ref
