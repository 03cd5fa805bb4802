"""Ready-made problems, built with the public Problem API only."""
from pathlib import Path

MODELS = Path(__file__).resolve().parent.parent.parent / "models"


def model_path(name: str) -> Path:
    """Path of a model shipped with pinped (``models/NAME``), in a checkout or an installed copy."""
    for base in (MODELS, Path(__file__).resolve().parent.parent / "models"):
        if (base / name).exists():
            return base / name
    return MODELS / name
