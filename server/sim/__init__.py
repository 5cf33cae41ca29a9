"""2D world of the simulated robot: differential-drive kinematics (courses come later)."""
