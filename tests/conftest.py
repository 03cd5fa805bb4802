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
