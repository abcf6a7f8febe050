"""Simulation: plants, the simulated operator, scenarios, faults, the offline simulator."""
