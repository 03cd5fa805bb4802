"""Parameter sweeps: many solves of a ready-made problem over a grid or list of build options,
warm-started along the sweep, on Dask or in this process (``pinped sweep SPEC --out DIR``)."""
from .run import SweepResult, run_sweep
from .spec import Spec, load_spec

__all__ = ["Spec", "SweepResult", "load_spec", "run_sweep"]
