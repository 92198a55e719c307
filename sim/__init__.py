"""The high-fidelity LRAUV world on MJX: hydrodynamics, fin servos, thruster, ocean currents,
scenes of N vehicles, and the task dynamics that run the shared UTracking task on it."""
