"""The DBFC layer (Fig. 1): command -> contact wrenches (eq 1-15) -> joint torques (eq 16-25).

Nothing here generates commands (that is :mod:`dbfc_gym.laws` and :mod:`dbfc_gym.walking`).
"""
