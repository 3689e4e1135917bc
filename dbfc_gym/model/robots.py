"""The robot descriptions: everything that is specific to one robot, in one place.

Every other module reads names and numbers from a :class:`RobotSpec` (the plant, the controller's
model, the DBFC layer's default contacts, the walker and its IK, the environments); none of them
spells a site, body or keyframe name of its own (``tests/test_robots.py`` greps for them).

- ``"humanoid"``: the bundled 75.6 kg, 1.61 m, 23-motor humanoid (``assets/humanoid.xml``);
- ``"g1"``: the Unitree G1, 29 DoF, 33.3 kg (``assets/g1.xml``, generated from MuJoCo Menagerie by
  :mod:`dbfc_gym.model.g1_mjcf`; BSD-3-Clause, Unitree Robotics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from dbfc_gym.errors import ConfigurationError

ASSETS = Path(__file__).resolve().parent / "assets"


@dataclass(frozen=True)
class FootSpec:
    """A flat rectangular foot: its sole site (the contact frame: origin at the centre of the sole,
    z along the normal, x forward) and the rectangle around it [m]."""

    site: str
    length: float
    width: float


@dataclass(frozen=True)
class RobotSpec:
    """One robot's names, contact geometry, keyframes and default gains.

    Attributes:
        name: the registry key (``gym.make(id, robot=name)``).
        xml_path: the MJCF both MuJoCo (plant) and Pinocchio (model) read.
        root_body: the floating base (free joint) body.
        feet: contact surfaces by DBFC contact name (``"left"``, ``"right"``).
        friction: μ of the contact QP's friction rows, below the simulated one [-].
        f_min: least normal force on a supporting foot [N].
        cop_margin: the COP is kept this far inside the sole's edges [m].
        torso_frame: site or body of the torso in the model (VMC torso torque, IK torso task).
        torso_body: the torso body in the plant (tilt, posture measurement).
        push_body: the body random pushes act on (at its COM).
        push_force: (min, max) magnitude of the environments' random pushes [N] (0.1 s each).
        hands: the hand sites (lifting, hand contacts).
        stand_keyframe: the standing keyframe (initial state, q_des of eq 25, the PD-mode pose).
        hold_keyframe: the lifting keyframe (both hands in front of the body).
        floor: the floor geom of the MJCF.
        joint_kp, joint_kd: joint feedback gains of eq (25) [N·m/rad, N·m·s/rad].
        com_kp, com_kd: the standing COM PD of eq (24) [1/s², 1/s].
        angular_gain: K of L̇_des = -K L [1/s].
        posture_kp, posture_kd: the torso posture PD of eq (26) [N·m/rad, N·m·s/rad].
        pd_gain, pd_damping: the ``pd`` action mode's stiffness (x the joint's torque limit)
            [1/rad] and damping (x the stiffness) [s].
        walking: overrides of :class:`~dbfc_gym.walking.gait.WalkingParameters` that scale with
            the robot (step width and length limits, step timing, apex height).
        lift: overrides of :class:`~envs.lift.LiftEnv`'s loads (bucket and drop masses) that the
            robot's arms can hold, and its lift gain.
        camera_distance: distance of the rendering camera from the root body [m].
        wrench_scale: the force and torque fields of the DBFC action spaces (L̇_des, VMC task
            wrenches) are scaled by this relative to the humanoid's (about the mass ratio) [-].
    """

    name: str
    xml_path: Path
    root_body: str
    feet: Mapping[str, FootSpec]
    torso_frame: str
    torso_body: str
    push_body: str
    hands: tuple[str, str]
    push_force: tuple[float, float] = (50.0, 150.0)
    friction: float = 0.8
    f_min: float = 10.0
    cop_margin: float = 0.01
    stand_keyframe: str = "stand"
    hold_keyframe: str = "hold"
    floor: str = "floor"
    joint_kp: float = 20.0
    joint_kd: float = 2.0
    com_kp: float = 40.0
    com_kd: float = 2.0 * math.sqrt(40.0)  # critically damped
    angular_gain: float = 5.0
    posture_kp: float = 150.0
    posture_kd: float = 150.0
    pd_gain: float = 5.0
    pd_damping: float = 0.05
    walking: Mapping[str, Any] = field(default_factory=dict)
    lift: Mapping[str, float] = field(default_factory=dict)
    camera_distance: float = 3.2
    wrench_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "feet", MappingProxyType(dict(self.feet)))
        object.__setattr__(self, "walking", MappingProxyType(dict(self.walking)))
        object.__setattr__(self, "lift", MappingProxyType(dict(self.lift)))
        if set(self.feet) != {"left", "right"}:
            raise ConfigurationError(f"robot {self.name}: feet must be 'left' and 'right', got {sorted(self.feet)}")

    @property
    def sole_sites(self) -> tuple[str, ...]:
        """The feet's sole sites, in the order of :attr:`feet`."""
        return tuple(foot.site for foot in self.feet.values())


HUMANOID = RobotSpec(
    name="humanoid",
    xml_path=ASSETS / "humanoid.xml",
    root_body="pelvis",
    feet={"left": FootSpec("l_sole", 0.24, 0.10), "right": FootSpec("r_sole", 0.24, 0.10)},
    torso_frame="torso",
    torso_body="torso",
    push_body="torso",
    hands=("l_hand", "r_hand"),
)
"""The bundled humanoid: 75.6 kg, 1.61 m, 23 torque motors, 0.24 x 0.10 m feet."""

G1 = RobotSpec(
    name="g1",
    xml_path=ASSETS / "g1.xml",
    root_body="pelvis",
    feet={"left": FootSpec("l_sole", 0.18, 0.06), "right": FootSpec("r_sole", 0.18, 0.06)},
    torso_frame="torso",
    torso_body="torso_link",
    push_body="torso_link",
    hands=("l_hand", "r_hand"),
    push_force=(22.0, 66.0),  # the humanoid's 50-150 N scaled by the weights (33.3 / 75.6 kg)
    # A 6 cm wide foot: the humanoid's 1 cm margin would give up a third of the lateral support.
    cop_margin=0.005,
    # The G1's small rotor armature bounds joint damping (about 2 I / dt ≈ 4 N·m·s/rad for the
    # wrists at 2 ms); 20 / 2 made the posture servo fight the recovery and cost 12-25 % of the
    # largest survived push.
    joint_kp=10.0,
    joint_kd=1.0,
    # Its torso is light: the humanoid's 150 / 150 overshoots (0.14 rad peak standing still, and
    # falls with the command held for a policy step); 80 / 20 halves the torso's swing after a
    # push of 0.27 m g (0.26 vs 0.84 rad without posture control).
    posture_kp=80.0,
    posture_kd=20.0,
    # Stiff enough to stand (the ankles must beat m g h ≈ 220 N·m/rad), damped little enough for
    # the small armature at 2 ms (0.05 x the stiffness chatters and falls).
    pd_gain=10.0,
    pd_damping=0.02,
    walking={
        # Its sole sites are 0.237 m apart standing: the first step keeps that width (0.22 walks too
        # but survived 11-12 of 14 ±80 N pushes over the step cycle, 0.237 all 14; 0.19 lost 70 N).
        "step_width": 0.237,
        # 0.32 s steps (0.16 m at 0.5 m/s): with the COM held at the standing 0.685 m the knee is
        # nearly straight at 0.16 m steps already; 0.5 s steps overextend it (past its -0.087 rad
        # limit) and fall in 3-5 s, 0.45 s falls by 4 s, 0.38-0.4 s walk but lose 70-100 N pushes
        # more often, 0.30 s falls unpushed (pelvis pitch runaway).
        "step_duration": 0.32,
        # 0.08 and 0.12 s both lost most 80-100 N pushes; 0.12 s even fell unpushed (speed runaway).
        "double_support_duration": 0.1,
        # 5 cm falls unpushed within 3.5-5 s at 0.32 s steps; 3-4 cm walk.
        "apex_height": 0.04,
        # Its torso is light: 150 / 150 overshoots standing, kd 40 falls walking in 4-10 s; 20 / 10
        # tilts it 0.27-0.34 rad with each swing (150 / 20: 0.16-0.19) and lost pushes more often.
        "torso_kp": 150.0,
        "torso_kd": 20.0,
        # Legs about 0.6 m long (the humanoid's 0.40 m forward step straightens the knee); the 6 cm
        # feet may come 9 cm closer than standing.
        "step_limits": {"max_forward": 0.3, "max_backward": 0.15, "min_width": 0.15, "max_width": 0.4},
    },
    camera_distance=2.4,
    wrench_scale=0.5,
    lift={"bucket_mass": 0.5, "drop_mass": 2.0, "lift_kp": 500.0},
)
"""The Unitree G1 (29 DoF, 33.3 kg, COM 0.685 m high standing, 0.18 x 0.06 m feet)."""

ROBOTS: dict[str, RobotSpec] = {spec.name: spec for spec in (HUMANOID, G1)}
"""The registered robots by name."""


def robot_spec(robot: str | RobotSpec, cop_margin: float | None = None) -> RobotSpec:
    """The :class:`RobotSpec` named ``robot`` (or ``robot`` itself), with ``cop_margin`` [m] in place
    of its own if given; ConfigurationError if unknown or the margin is negative."""
    if not isinstance(robot, RobotSpec):
        if robot not in ROBOTS:
            raise ConfigurationError(f"unknown robot {robot!r}; choose one of {sorted(ROBOTS)}")
        robot = ROBOTS[robot]
    if cop_margin is None:
        return robot
    if not (math.isfinite(cop_margin) and cop_margin >= 0.0):
        raise ConfigurationError(f"cop_margin must be finite and >= 0, got {cop_margin}")
    return replace(robot, cop_margin=float(cop_margin))
