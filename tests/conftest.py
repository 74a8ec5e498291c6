import pytest

from predgait import paths


@pytest.fixture(scope="session")
def cp_root():
    return paths.predictcpgait_root()


@pytest.fixture(scope="session")
def cp_model_path(cp_root):
    return cp_root / "OpenSimModel" / "subject1" / "subject1_MRI.osim"


@pytest.fixture(scope="session")
def gait2d_model_path():
    return paths.opensim_models_root() / "Models" / "Gait10dof18musc" / "gait10dof18musc.osim"
