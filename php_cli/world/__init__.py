"""The simulated world: towns, lanes, routes, lights, pedestrians, traffic, expert, infractions."""
