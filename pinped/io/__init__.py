"""Result files: atomic writes, OpenSim storage (.sto) and CSV export."""
