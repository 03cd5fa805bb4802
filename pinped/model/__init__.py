"""Models: a URDF read by Pinocchio plus pinped's own elements (loop closures, muscles, settings)."""
from .model import Loop, Model, load_model

__all__ = ["Loop", "Model", "load_model"]
