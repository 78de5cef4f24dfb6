"""The code's shape rules (docs/architecture.md): no function over 100 lines, in Python or in Rust."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 100


def _python_functions():
    for path in sorted((ROOT / "python" / "navscope").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield f"{path.relative_to(ROOT)}:{node.lineno} {node.name}", node.end_lineno - node.lineno + 1


_FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)")


def _rust_functions():
    """Each fn's lines from its signature to the brace that closes its body (braces in format strings pair)."""
    for path in sorted([*(ROOT / "crates").rglob("*.rs"), *(ROOT / "src").rglob("*.rs")]):
        lines = path.read_text().splitlines()
        for i, line in enumerate(lines):
            m = _FN.match(line)
            if not m:
                continue
            depth, opened = 0, False
            for j in range(i, len(lines)):
                text = lines[j].split("//")[0]
                if not opened and text.rstrip().endswith(";") and "{" not in text:
                    break  # a declaration without a body
                depth += text.count("{") - text.count("}")
                opened = opened or "{" in text
                if opened and depth <= 0:
                    yield f"{path.relative_to(ROOT)}:{i + 1} {m.group(5)}", j - i + 1
                    break


def test_the_length_rule_sees_functions():
    py = dict(_python_functions())
    rs = dict(_rust_functions())
    assert len(py) > 500 and len(rs) > 200
    assert any(name.endswith(" push") and 10 < n <= LIMIT for name, n in rs.items())


def test_no_function_over_100_lines():
    long = [f"{name} ({n} lines)" for name, n in [*_python_functions(), *_rust_functions()] if n > LIMIT]
    assert not long, "split by meaning: " + ", ".join(long)
