"""Parsing of ``<pinped:muscle>`` elements (placeholder until the muscle library lands)."""


def parse_muscles(root, model):
    """Return the tuple of muscle specs declared in the model file (none yet)."""
    return ()
