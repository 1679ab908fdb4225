"""Test-session fixtures, the run's kernel cache and the order the xdist workers take
the tests in.

Kernel cache: every process of the run (xdist workers, the Pythons and C hosts the tests
start, FMU warm-ups) uses the one the package chooses here (``kernel_cache.cache_root``),
pinned in ``LEAFSPRING_FMU_CACHE_DIR`` so that a test that points ``XDG_CACHE_HOME``
elsewhere (for the reduction cache) does not send the kernels to an empty folder. Under
xdist the controller fills it before the workers start (``fill_kernel_cache.py``: the
installed package and the FMUs' copy at once, one core each), so that no two workers
compile the same kernels.

Order (``--dist loadgroup``): tests that share a module-scoped fixture are one xdist group
(one worker sets the fixture up once); groups and tests marked ``slow`` start first, so
that the short ones fill the end of the run on both workers.
"""
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

from leafspring_fmu.kernel_cache import CACHE_DIR_VARIABLE, cache_root

os.environ.setdefault(CACHE_DIR_VARIABLE, str(cache_root()))
FILL = Path(__file__).with_name("fill_kernel_cache.py")


def pytest_sessionstart(session):
    """The xdist controller, before the workers start: ``fill_kernel_cache.py package``
    and ``... fmu`` at once. A failure is reported and the run goes on (the tests that
    need those kernels compile them, and fail on what failed here)."""
    if not session.config.pluginmanager.has_plugin("dsession"):
        return
    with tempfile.TemporaryDirectory(prefix="leafspring_fill_") as tmp:
        fills = {what: subprocess.Popen([sys.executable, str(FILL), what, tmp], text=True,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
                 for what in ("package", "fmu")}
        for what, fill in fills.items():
            output = fill.communicate()[0]
            if fill.returncode != 0:
                sys.stderr.write(f"conftest: {FILL.name} {what} failed (status "
                                 f"{fill.returncode}):\n{output[-4000:]}\n")


@pytest.hookimpl(trylast=True)         # after pytest's own grouping by fixture
def pytest_collection_modifyitems(config, items):
    groups = _module_fixture_groups(items)
    for item in items:
        if item in groups:
            item.add_marker(pytest.mark.xdist_group(groups[item]))
    slow_groups = {groups[i] for i in items if i in groups and i.get_closest_marker("slow")}
    items.sort(key=lambda i: not (i.get_closest_marker("slow") or groups.get(i) in slow_groups))


def _module_fixture_groups(items) -> dict:
    """item -> group name, for the items that use a module-scoped fixture: the items of
    one file connected through such fixtures form one group, named after the file and
    the first of its fixtures."""
    parent = {}

    def root(key):
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    used = {}
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        keys = [(item.path.name, name) for name, defs in (info.name2fixturedefs.items() if info else ())
                if defs[-1].scope == "module"]
        for key in keys[1:]:
            parent[root(key)] = root(keys[0])
        if keys:
            used[item] = keys[0]
    return {item: "::".join(root(key)) for item, key in used.items()}


@pytest.fixture(scope="session")
def fmu(tmp_path_factory):
    """The taper-4leaf FMU, built once for the session: (path, model description,
    extracted folder). Its build fills the kernel cache, so no process that runs it
    compiles its kernels again."""
    from leafspring_fmu import build_fmu
    tmp = tmp_path_factory.mktemp("fmu")
    path = build_fmu("taper-4leaf", tmp / "taper-4leaf.fmu")
    return path, read_model_description(str(path)), extract(str(path), unzipdir=str(tmp / "x"))
