"""The high-fidelity LRAUV world on MJX: hydrodynamics, fin servos, thruster, ocean currents,
scenes of N vehicles. Being the lowest floor, it also holds the two utilities every command of the
project shares: atomic file writes (`sim.atomic`) and the command line's checks and one-line errors
(`sim.cli`)."""
