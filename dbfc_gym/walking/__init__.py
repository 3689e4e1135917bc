"""Walking (section V-E): footsteps, preview control (33), swing feet (35), IK, gait, the walker."""

from dbfc_gym.walking.walker import WalkingController, WalkingParameters

__all__ = ["WalkingController", "WalkingParameters"]
