"""The closed loop around the plant: trajectories, controller, sensors, recording."""
