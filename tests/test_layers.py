"""Issue 12: the package layout is the architecture. Oracle: the layer order written in each
subpackage's ``__init__`` docstring (errors, cache < inputs < model < engine < schema < analysis <
studies < report < api/cli); every import in every module is parsed (ast) and checked against it,
so an import that runs back up, or that reaches into another module's private names, fails here."""

import ast
from pathlib import Path

import workbench

PKG = Path(workbench.__file__).resolve().parent
LAYER = {"errors": 0, "cache": 0, "inputs": 1, "model": 2, "engine": 3, "schema": 4, "analysis": 5, "studies": 6,
         "report": 7, "api": 8, "cli": 8, "__init__": 8}


def _modules():
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(PKG).with_suffix("")
        yield p, list(rel.parts)


def _layer(parts: list[str]) -> int:
    return LAYER[parts[0]]


def _imports(path: Path, parts: list[str]):
    """(module parts inside workbench, imported names) for every import of a workbench module."""
    tree = ast.parse(path.read_text())
    pkg = parts[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "workbench":
                target = node.module.split(".")[1:]
            else:
                continue
            yield target, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "workbench":
                    yield a.name.split(".")[1:], []


def test_every_module_sits_in_a_known_layer():
    """Oracle: the layer table above names every subpackage and top-level module; a new file outside
    it must be placed deliberately."""
    assert {parts[0] for _, parts in _modules()} <= set(LAYER)


def test_no_import_runs_back_up_the_layers():
    """Oracle: the layer order; a module may import its own layer and the ones below, never above."""
    bad = []
    for path, parts in _modules():
        for target, names in _imports(path, parts):
            if not target:              # "from .. import __version__" (the package itself)
                continue
            if target == parts[:-1]:    # "from . import fit": a sibling module by name
                target = target + names[:1]
            if _layer(target) > _layer(parts):
                bad.append(f"{'/'.join(parts)} imports {'.'.join(target)}")
    assert not bad, bad


def test_no_module_imports_another_modules_private_names():
    """Oracle: Python's convention that a leading underscore is module-private."""
    bad = []
    for path, parts in _modules():
        for target, names in _imports(path, parts):
            bad += [f"{'/'.join(parts)}: {'.'.join(target)}.{n}" for n in names
                    if n.startswith("_") and not n.startswith("__")]
    assert not bad, bad
