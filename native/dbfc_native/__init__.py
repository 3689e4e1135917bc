"""Compiled DBFC controller step (Stephens & Atkeson 2010) for dbfc-gym.

:class:`RobotModel` is the Pinocchio model and dynamic terms of eq (16)-(17); :class:`Controller`
runs one two-stage DBFC step (contact QP eq 6-15, then eq 20, feedback eq 25) or the joint QP of
eq (18) at the model's last update. Both mirror dbfc_gym's Python reference to round-off; the
Python side validates commands (NaN, names) and builds the contact rows (eq 8-13). :class:`WholeBodyIK`
is the walker's inverse kinematics (dbfc_gym.walking.ik).
"""

from __future__ import annotations

import pinocchio as _pinocchio

from dbfc_native._build_info import PINOCCHIO_VERSION as BUILT_AGAINST_PINOCCHIO

# A module built against one libpinocchio and run with another imported silently and aborted in
# buildModel: refuse before the extension is loaded.
if _pinocchio.__version__ != BUILT_AGAINST_PINOCCHIO:
    raise ImportError(
        f"dbfc_native was built against pinocchio {BUILT_AGAINST_PINOCCHIO} but pinocchio "
        f"{_pinocchio.__version__} is installed: pip install pin=={BUILT_AGAINST_PINOCCHIO}"
    )

from dbfc_native._core import (
    BalanceNominal,
    Controller,
    CopFeedback,
    MujocoLink,
    PdLaw,
    RecoverNominal,
    RobotModel,
    Sensors,
    SolveResult,
    StepCommand,
    TrackingNominal,
    WholeBodyIK,
    run_physics,
)

CONTACT_PATHS = ("single_support_direct", "qp", "least_squares", "failed")
"""SolveResult.path indexes this tuple: the values of dbfc_gym.contact_qp.ContactPath."""

__all__ = [
    "BUILT_AGAINST_PINOCCHIO",
    "CONTACT_PATHS",
    "BalanceNominal",
    "Controller",
    "CopFeedback",
    "MujocoLink",
    "PdLaw",
    "RecoverNominal",
    "RobotModel",
    "Sensors",
    "SolveResult",
    "StepCommand",
    "TrackingNominal",
    "WholeBodyIK",
    "run_physics",
]
