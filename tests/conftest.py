"""Test-session fixtures."""
import pytest
from fmpy import extract, read_model_description


@pytest.fixture(scope="session")
def fmu(tmp_path_factory):
    """The taper-4leaf FMU, built once for the session: (path, model description,
    extracted folder). numba caches its kernels beside the package in the extracted
    folder, so only the first process that runs it there compiles them."""
    from leafspring_fmu import build_fmu
    tmp = tmp_path_factory.mktemp("fmu")
    path = build_fmu("taper-4leaf", tmp / "taper-4leaf.fmu")
    return path, read_model_description(str(path)), extract(str(path), unzipdir=str(tmp / "x"))
