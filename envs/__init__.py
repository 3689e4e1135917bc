"""Gymnasium environments of dbfc-gym, one task a module; registered by ``import dbfc_gym``.

- ``dbfc_gym/Balance-v0`` (:mod:`envs.balance`): stand and recover from pushes.
- ``dbfc_gym/Posture-v0`` (:mod:`envs.posture`): as Balance, pushes at mid-torso, keep the torso
  at θ_des with a virtual torso torque (eq 26-28).
- ``dbfc_gym/Lift-v0`` (:mod:`envs.lift`): hold a bucket while masses drop into it (eq 29-32).
- ``dbfc_gym/Walk-v0`` (:mod:`envs.walk`): walk at a commanded velocity (Section V-E, eq 33-35).
- ``dbfc_gym/Recover-v0`` (:mod:`envs.recover`): Balance's pushes with protective steps allowed.
"""
