"""Every module of the package imports: a broken import fails here, never turns into a skipped test elsewhere."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import pytest

import navscope


def _modules() -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages(navscope.__path__, prefix="navscope."))


def test_the_package_has_its_parts():
    names = set(_modules())
    for part in (
        "navscope.sim",
        "navscope.io",
        "navscope.nav",
        "navscope.evaluate",
        "navscope.singularity",
        "navscope.report",
        "navscope.campaign",
        "navscope.viz",
        "navscope._core",
        "navscope.cli",
    ):
        assert part in names, part


@pytest.mark.parametrize("name", _modules())
def test_module_imports(name):
    importlib.import_module(name)


def test_cli_help_is_fast_to_reach():
    """`navscope --help` imports no library stage (the CLI imports them inside each command)."""
    code = (
        "import sys, navscope.cli; heavy = [m for m in ('navscope.sim', 'navscope.singularity', 'navscope.report',"
        " 'mujoco', 'matplotlib', 'dask') if m in sys.modules]; print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"imported at CLI start-up: {out.stdout.strip()}"
