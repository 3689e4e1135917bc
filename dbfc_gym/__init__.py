"""dbfc-gym: Dynamic Balance Force Control (Stephens & Atkeson, IROS 2010) as a structured action
space for humanoid reinforcement learning.

The DBFC layer (this package) turns a physical command (desired COM acceleration, angular-momentum
rate, virtual-model-control task wrenches) into joint torques for a MuJoCo humanoid.
"""

from dbfc_gym.dbfc.command import Command, TaskWrench
from dbfc_gym.dbfc.contact import ContactSurface, foot_contacts
from dbfc_gym.dbfc.contact_qp import ContactPath, ContactSolution, ContactWrenchQP
from dbfc_gym.dbfc.controller import ControlOutput, DBFCController
from dbfc_gym.errors import (
    ConfigurationError,
    DBFCError,
    InvalidCommandError,
    SimulationDivergedError,
    UnknownFrameError,
)
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.model.robots import ROBOTS, FootSpec, RobotSpec, robot_spec
from dbfc_gym.sim.plant import Plant, center_of_pressure

__all__ = [
    "ROBOTS",
    "Command",
    "ConfigurationError",
    "ContactPath",
    "ContactSolution",
    "ContactSurface",
    "ContactWrenchQP",
    "ControlOutput",
    "DBFCController",
    "DBFCError",
    "FootSpec",
    "InvalidCommandError",
    "Plant",
    "RobotModel",
    "RobotSpec",
    "SimulationDivergedError",
    "TaskWrench",
    "UnknownFrameError",
    "center_of_pressure",
    "foot_contacts",
    "robot_spec",
]
__version__ = "0.1.0"

# Environments live in the top-level ``envs`` package; string entry points keep this package free of
# any import of it (dbfc_gym must not depend on envs).
from dbfc_gym._registration import register_envs

register_envs()
