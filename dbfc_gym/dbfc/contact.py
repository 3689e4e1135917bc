"""Contact surfaces and the linear (and conic) constraints on their wrenches, eq (8)-(13).

A contact wrench F_i = [F; M] (6,) is expressed in world axes, the moment taken about the contact
frame's origin (the sole site, the centre of the foot's base). The constraints are written in the
contact frame (x forward, y left, z along the surface normal) and rotated to world axes, so a
yawed or tilted foot is handled exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dbfc_gym.errors import ConfigurationError
from dbfc_gym.model.robots import RobotSpec
from dbfc_gym.validation import positive


@dataclass(frozen=True)
class ContactSurface:
    """A flat rectangular contact with Coulomb friction (a foot sole, or a hand on a surface).

    Attributes:
        frame: MJCF site whose origin is the centre of the surface and whose z axis is its normal.
        d_x_minus, d_x_plus: COP bounds along the frame's x axis, eq (10) [m]
            (d_x_minus < 0 < d_x_plus for a surface around its frame origin).
        d_y_minus, d_y_plus: COP bounds along y, eq (9) [m].
        mu: Coulomb friction coefficient μ of eq (11)-(13) [-].
        f_min: least normal force F_z kept on a supporting contact [N]; keeps the COP bounds
            meaningful and the contact from lifting off.
        torsion_arm: lever arm of the yaw-moment bound |M_z| <= μ·torsion_arm·F_z [m]; without it
            the QP may answer with huge opposite yaw moments on two feet.
    """

    frame: str
    d_x_minus: float
    d_x_plus: float
    d_y_minus: float
    d_y_plus: float
    mu: float
    f_min: float = 10.0
    torsion_arm: float | None = None

    def __post_init__(self) -> None:
        positive(self.mu, f"friction coefficient mu of {self.frame}")
        positive(self.d_x_plus - self.d_x_minus, f"length (d_x_plus - d_x_minus) of {self.frame}")
        positive(self.d_y_plus - self.d_y_minus, f"width (d_y_plus - d_y_minus) of {self.frame}")
        if not (self.d_x_minus <= 0.0 <= self.d_x_plus and self.d_y_minus <= 0.0 <= self.d_y_plus):
            raise ConfigurationError(f"the origin of {self.frame} must lie inside its COP bounds")
        if not np.isfinite(self.f_min) or self.f_min < 0.0:
            raise ConfigurationError(f"f_min of {self.frame} must be >= 0, got {self.f_min}")
        if self.torsion_arm is None:
            half_width = 0.5 * min(self.d_x_plus - self.d_x_minus, self.d_y_plus - self.d_y_minus)
            object.__setattr__(self, "torsion_arm", half_width)
        else:
            positive(self.torsion_arm, f"torsion_arm of {self.frame}")

    @classmethod
    def rectangle(
        cls,
        frame: str,
        length: float,
        width: float,
        mu: float,
        f_min: float = 10.0,
        cop_margin: float = 0.0,
    ) -> ContactSurface:
        """A rectangle ``length`` x ``width`` [m] centred on ``frame``, COP kept ``cop_margin`` [m]
        inside its edges."""
        length = positive(length, f"length of {frame}")
        width = positive(width, f"width of {frame}")
        hx = positive(0.5 * length - cop_margin, f"half-length minus cop_margin of {frame}")
        hy = positive(0.5 * width - cop_margin, f"half-width minus cop_margin of {frame}")
        return cls(frame, -hx, hx, -hy, hy, mu, f_min, 0.5 * min(length, width))

    def local_inequalities(self, friction_cone: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Rows (B, c) of B f <= c on the local wrench f = [F_x, F_y, F_z, M_x, M_y, M_z].

        COP eq (9) d_y⁻ <= M_x/F_z <= d_y⁺ and eq (10) d_x⁻ <= -M_y/F_z <= d_x⁺, multiplied out by
        F_z > 0; the friction pyramid eq (12)-(13) |F_x|, |F_y| <= μ/√2 F_z unless ``friction_cone``
        (then the exact cone (11) is a separate second-order cone, see :meth:`cone_rows`); the yaw
        bound |M_z| <= μ·torsion_arm·F_z; and F_z >= f_min.
        """
        rows = [
            [0, 0, -self.d_y_plus, 1, 0, 0],  # M_x - d_y⁺ F_z <= 0
            [0, 0, self.d_y_minus, -1, 0, 0],  # d_y⁻ F_z - M_x <= 0
            [0, 0, -self.d_x_plus, 0, -1, 0],  # -M_y - d_x⁺ F_z <= 0
            [0, 0, self.d_x_minus, 0, 1, 0],  # M_y + d_x⁻ F_z <= 0
        ]
        if not friction_cone:
            k = self.mu / np.sqrt(2.0)
            rows += [[1, 0, -k, 0, 0, 0], [-1, 0, -k, 0, 0, 0], [0, 1, -k, 0, 0, 0], [0, -1, -k, 0, 0, 0]]
        k_yaw = self.mu * self.torsion_arm
        rows += [[0, 0, -k_yaw, 0, 0, 1], [0, 0, -k_yaw, 0, 0, -1], [0, 0, -1, 0, 0, 0]]
        c = np.zeros(len(rows))
        c[-1] = -self.f_min
        return np.array(rows, dtype=float), c

    def inequalities(self, rotation: np.ndarray, friction_cone: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(B, c) of eq (8) on the world-axes wrench, for a surface frame with world ``rotation``."""
        B_local, c = self.local_inequalities(friction_cone)
        return rotate_rows(B_local, rotation), c

    def cone_rows(self, rotation: np.ndarray) -> np.ndarray:
        """A (3 x 6) with A F = (μ F_z, F_x, F_y) in the surface frame: the exact friction cone (11)
        is ``A F ∈ SOC(3)``, i.e. ||(F_x, F_y)|| <= μ F_z."""
        Rt = np.asarray(rotation).T
        A = np.zeros((3, 6))
        A[0, 0:3] = self.mu * Rt[2]
        A[1, 0:3] = Rt[0]
        A[2, 0:3] = Rt[1]
        return A


def rotate_rows(B_local: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Rows on a local wrench [F; M] as rows on the world wrench: f_local = blkdiag(Rᵀ, Rᵀ) f_world."""
    Rt = np.asarray(rotation).T
    rows = len(B_local)
    # Both halves in one matmul: stack [B_F; B_M] (2 rows x 3) and split the product back.
    stacked = np.concatenate([B_local[:, 0:3], B_local[:, 3:6]]) @ Rt
    return np.concatenate([stacked[:rows], stacked[rows:]], axis=1)


def foot_contacts(
    robot: RobotSpec, mu: float | None = None, f_min: float | None = None, cop_margin: float | None = None
) -> dict[str, ContactSurface]:
    """The sole contacts of ``robot``, keyed ``"left"`` / ``"right"``.

    μ, f_min and the COP margin default to the robot description's: μ below the simulated 1.0 and
    the COP kept inside the sole, margins that keep the desired wrenches realisable by the soft
    MuJoCo contact.
    """
    mu = robot.friction if mu is None else mu
    f_min = robot.f_min if f_min is None else f_min
    cop_margin = robot.cop_margin if cop_margin is None else cop_margin
    return {
        side: ContactSurface.rectangle(foot.site, foot.length, foot.width, mu, f_min, cop_margin)
        for side, foot in robot.feet.items()
    }
