"""The README's Python API example runs as written and says what it prints."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_python_api_example_runs_and_recovers_the_motion():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Python API"):]
    code = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    env: dict = {}
    exec(compile(code, str(README), "exec"), env)  # noqa: S102 - our own documentation
    import navscope

    r = navscope.match(env["data_xy"], env["model_xy"], variant="plicp-at")
    np.testing.assert_allclose(r.pose, (0.10, 0.03, np.deg2rad(2.0)), atol=1e-4)
    assert env["o"].poses.shape == (2, 3)
