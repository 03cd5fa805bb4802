import os

# The dense LAPACK calls of the tests are small; BLAS threads only contend on a 2-core machine
# (measured: a 300 x 420 SVD took 0.055 s with one thread and 2.2 s with the default under load).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
MODELS = ROOT / "models"


@pytest.fixture(scope="session")
def simple_model():
    from pinped.model import load_model

    return load_model(MODELS / "simple_pedal.urdf")


@pytest.fixture(scope="session")
def di_model():
    from pinped.model import load_model

    return load_model(MODELS / "double_integrator.urdf")
