"""Sensing: the robot's sensors (encoders, gyro, localisation fixes) and actuators (motor lag,
command delay), applied alike to every plant, and what the controller is handed instead of the truth.
May import plants, checks, params and controllers; never the scenario, the loop or anything above."""
