"""Test-session fixtures."""
import pytest
from fmpy import extract, read_model_description


@pytest.fixture(scope="session")
def fmu(tmp_path_factory):
    """The taper-4leaf FMU, built once for the session: (path, model description,
    extracted folder). Its build fills the kernel cache, so no process that runs it
    compiles its kernels again."""
    from leafspring_fmu import build_fmu
    tmp = tmp_path_factory.mktemp("fmu")
    path = build_fmu("taper-4leaf", tmp / "taper-4leaf.fmu")
    return path, read_model_description(str(path)), extract(str(path), unzipdir=str(tmp / "x"))
