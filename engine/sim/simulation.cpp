// Simulation driver (being written).
