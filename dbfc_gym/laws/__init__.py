"""The paper's feedback laws that generate DBFC commands: COM PD (24, 34), angular-momentum
damping, torso posture (26), the standing balance controller (V-A), lifting (29-32)."""
