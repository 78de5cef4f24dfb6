"""The hand-written stubs python/navscope/_core.pyi must describe the compiled extension exactly: the same
public names, and for every function and method the same parameter names, order and defaults."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import navscope.icp.matching
from navscope import _core

STUB = Path(__file__).resolve().parents[1] / "python" / "navscope" / "_core.pyi"


def _stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text())


def _params(fn: ast.FunctionDef) -> list[tuple[str, str | None]]:
    args = fn.args
    names = [a.arg for a in args.args]
    defaults: list[str | None] = [None] * (len(names) - len(args.defaults)) + [ast.unparse(d) for d in args.defaults]
    out = list(zip(names, defaults))
    return [p for p in out if p[0] != "self"]


def _runtime_params(obj) -> list[tuple[str, str | None]]:
    sig = inspect.signature(obj)
    out = []
    for p in sig.parameters.values():
        if p.name == "self":
            continue
        out.append((p.name, None if p.default is inspect.Parameter.empty else repr(p.default)))
    return out


def test_stub_names_match_the_extension():
    tree = _stub_tree()
    stub_names = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    stub_names |= {
        t.id for n in tree.body if isinstance(n, ast.AnnAssign) for t in [n.target] if isinstance(t, ast.Name)
    }
    runtime = {n for n in dir(_core) if not n.startswith("_")} | {"__version__"}
    stub_public = {n for n in stub_names if not n.startswith("_") or n == "__version__"}
    assert stub_public == runtime


def _functions():
    for node in _stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            yield node.name, node, getattr(_core, node.name)
        if isinstance(node, ast.ClassDef):
            cls = getattr(_core, node.name)
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    is_prop = any(isinstance(d, ast.Name) and d.id == "property" for d in item.decorator_list)
                    if is_prop:
                        assert isinstance(
                            inspect.getattr_static(cls, item.name), type(inspect.getattr_static(cls, "pose"))
                        )
                        continue
                    target = cls if item.name == "__init__" else getattr(cls, item.name)
                    yield f"{node.name}.{item.name}", item, target


@pytest.mark.parametrize("name,node,obj", list(_functions()), ids=lambda x: x if isinstance(x, str) else "")
def test_stub_signature_matches(name, node, obj):
    assert _params(node) == _runtime_params(obj), name


def test_class_members_match():
    tree = _stub_tree()
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            cls = getattr(_core, node.name)
            stub = {i.name for i in node.body if isinstance(i, ast.FunctionDef) and i.name != "__init__"}
            runtime = {n for n in vars(cls) if not n.startswith("_")}
            assert stub == runtime, node.name


def test_stub_constants_match_the_extension():
    # every module-level constant of the stubs has the declared type at runtime
    for node in _stub_tree().body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        name, ann = node.target.id, ast.unparse(node.annotation)
        value = getattr(_core, name)
        if ann == "str":
            assert isinstance(value, str), name
        elif ann == "tuple[str, ...]":
            assert isinstance(value, tuple) and value and all(isinstance(v, str) for v in value), name
        elif ann == "tuple[dict[str, Any], ...]":
            assert isinstance(value, tuple) and value and all(isinstance(v, dict) for v in value), name
            keys = {
                "PARAMETERS": {"name", "kind", "default", "min", "max", "min_exclusive", "choices", "doc"},
                "VARIANT_DEFAULTS": {"variant", "name", "value", "reason"},
            }[name]
            assert all(set(v) == keys for v in value), name
        else:
            pytest.fail(f"{name}: no runtime check for the stub type {ann}")


def test_binding_defaults_are_the_parameter_tables():
    # zhang_threshold's keyword defaults (a literal in the binding's signature) are the table's
    table = {p["name"]: p["default"] for p in _core.PARAMETERS}
    for fn in (_core.zhang_threshold, navscope.icp.matching.zhang_threshold):
        sig = inspect.signature(fn).parameters
        for name in ("xi_bins", "xi_valley_ratio"):
            assert sig[name].default == table[name], (fn, name)
