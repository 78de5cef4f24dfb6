import subprocess
import sys

import navscope


def test_version_and_help():
    out = subprocess.run([sys.executable, "-m", "navscope.cli", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"navscope {navscope.__version__}"
    out = subprocess.run([sys.executable, "-m", "navscope.cli", "--help"], capture_output=True, text=True, check=True)
    for cmd in ["simulate", "run", "evaluate", "singularities", "analyze", "report", "demo", "convert", "campaign", "info", "test"]:
        assert cmd in out.stdout
