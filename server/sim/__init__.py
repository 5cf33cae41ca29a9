"""2D world of the simulated robot: differential-drive kinematics, courses as data files
(pins, walls, gates, start and goal), collisions and automatic scoring."""
