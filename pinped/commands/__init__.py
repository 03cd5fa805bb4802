"""Sub-commands of the pinped CLI, one module per command family."""
