"""The one YAML reader of navscope's own files (worlds, run configurations, campaigns, test specs, a ROS 2
bag's metadata): PyYAML's safe loader, with three more refusals made on the composed node graph, before any
Python object is built or walked.

- **Duplicate keys**: a key given twice in one mapping (``friction: 0.5`` ... ``friction: 0.9``) is refused
  with the line of the second; PyYAML would silently keep the last.
- **Alias bombs**: aliases share their node, so a few hundred bytes can describe 10^9 leaves ("billion
  laughs"); any later walk of the data (the finite-number check of a world) then runs for hours. The size of
  the document with every alias expanded is counted on the node graph (each node once, memoised) and refused
  above :data:`MAX_NODES`; a recursive alias (``&a [*a]``) is refused too.
- **Nesting**: deeper than :data:`MAX_DEPTH` levels is refused (PyYAML's composer would end in a
  ``RecursionError``).

Every refusal is a ``yaml.MarkedYAMLError`` with the line, so that each reader's existing "not valid YAML"
message names the file and the line.
"""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["MAX_DEPTH", "MAX_NODES", "safe_load"]

#: the most nodes a document may have with its aliases expanded (a large world has some 10^4)
MAX_NODES = 500_000
#: the deepest nesting of mappings and lists
MAX_DEPTH = 100


def _error(problem: str, node: yaml.Node | None) -> yaml.MarkedYAMLError:
    return yaml.MarkedYAMLError(problem=problem, problem_mark=node.start_mark if node is not None else None)


def _check(root: yaml.Node) -> None:
    size: dict[int, int] = {}
    # iterative post-order walk of the node graph: each node's expanded size once (aliases share nodes)
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 0, False)]
    active: set[int] = set()
    while stack:
        node, depth, done = stack.pop()
        nid = id(node)
        if done:
            active.discard(nid)
            if isinstance(node, yaml.MappingNode):
                kids = [n for pair in node.value for n in pair]
            else:
                kids = list(node.value)
            total = 1 + sum(size[id(k)] for k in kids)
            if total > MAX_NODES:
                raise _error(
                    f"expands to more than {MAX_NODES} values through its aliases (&anchor / *alias); "
                    "write the values out or use fewer nested aliases",
                    node,
                )
            size[nid] = total
            continue
        if nid in size:
            continue
        if nid in active:
            raise _error("a recursive alias (an anchor that contains itself) is not allowed", node)
        if isinstance(node, yaml.ScalarNode):
            size[nid] = 1
            continue
        if depth > MAX_DEPTH:
            raise _error(f"nested deeper than {MAX_DEPTH} levels", node)
        if isinstance(node, yaml.MappingNode):
            seen: dict[tuple[str, str], yaml.Node] = {}
            for k, _ in node.value:
                if isinstance(k, yaml.ScalarNode) and k.tag != "tag:yaml.org,2002:merge":
                    key = (k.tag, k.value)
                    if key in seen:
                        first = seen[key].start_mark.line + 1
                        raise _error(f"duplicate key {k.value!r} (first on line {first}); give each key once", k)
                    seen[key] = k
            kids = [n for pair in node.value for n in pair]
        else:
            kids = list(node.value)
        active.add(nid)
        stack.append((node, depth, True))
        stack.extend((k, depth + 1, False) for k in kids if id(k) not in size)


def _check_depth(text: str | bytes) -> None:
    """Refuse nesting deeper than MAX_DEPTH from the parser's events (the parser is not recursive; the
    composer, which builds the nodes, is)."""
    depth = 0
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise yaml.MarkedYAMLError(problem=f"nested deeper than {MAX_DEPTH} levels", problem_mark=ev.start_mark)
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def safe_load(text: str | bytes) -> Any:
    """``yaml.safe_load(text)`` with duplicate keys, alias bombs and deep nesting refused (see the module)."""
    _check_depth(text)
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()
