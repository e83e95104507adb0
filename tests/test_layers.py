"""The layers of ``src/hoigen/__init__.py`` hold: no module imports (at its top or inside a function)
from a higher layer, nor from another package of its own layer, and the imports make no circle."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "hoigen"
# the package's layers, bottom up (hoigen/__init__.py); pipeline in three floors of its own
LAYERS = [
    ["errors"],
    ["geometry", "diffusion"],
    ["io"],
    ["data"],
    ["models", "export"],
    ["train", "viz"],
    ["pipeline.body"],
    ["pipeline.engine"],
    ["pipeline"],
    ["eval", "serve"],
    ["cli"],
]


def _part(module: str) -> str:
    """The layer part of a module name: 'pipeline.engine', 'pipeline', 'models', ..."""
    bits = module.split(".")[1:]  # without 'hoigen'
    if bits[:1] == ["pipeline"] and bits[1:2] in (["body"], ["engine"]):
        return ".".join(bits[:2])
    return bits[0] if bits else ""


FLOOR = {part: i for i, parts in enumerate(LAYERS) for part in parts}


def _imports() -> dict[str, set[str]]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module)  # and each name, which may be a module (`from x import chain`)
                found.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
        out[name] = {m for m in found if m.startswith("hoigen.")}
    return out


def test_no_import_runs_up_or_across_a_layer():
    bad = []
    for module, targets in _imports().items():
        if module == "hoigen":
            continue
        here = _part(module)
        for t in targets:
            there = _part(t)
            if there == here:
                continue
            if FLOOR[there] >= FLOOR[here]:
                bad.append(f"{module} -> {t}")
    assert not bad, bad


def test_the_modules_import_no_circle():
    graph = _imports()
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for t in graph.get(m, ()):
            if t not in graph:
                continue  # a name inside a module: its module is an import of its own
            if state.get(t) == 1:
                raise AssertionError(" -> ".join([*path, t]))
            if not state.get(t):
                visit(t, [*path, t])
        state[m] = 2

    for m in graph:
        if not state.get(m):
            visit(m, [m])
