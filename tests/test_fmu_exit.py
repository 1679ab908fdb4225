"""Processes that use the FMU end with status 0, however they end (issue 12): a short
count of each case of benchmarks/bench_exit.py (which runs the full counts), on the
session's FMU (its numba cache is compiled by the first run there)."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_exit import prepare, run_case  # noqa: E402

RUNS = {"libcosim": 1}   # libcosim unpacks the FMU anew each run: numba compiles each time


@pytest.fixture(scope="module")
def exit_fmu(fmu, tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc for the C host")
    path, _, unzipdir = fmu
    return prepare(tmp_path_factory.mktemp("exit"), Path(path), Path(unzipdir))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["fmu2slave_no_free", "fmu2slave_free_instance",
                                  "fmu2slave_free_library", "simulate_fmu", "c_host", "libcosim"])
def test_every_run_exits_with_status_zero(exit_fmu, case):
    result = run_case(case, exit_fmu, RUNS.get(case, 5))
    assert result["non_zero"] == 0, result
