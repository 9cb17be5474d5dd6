"""The package's layer contract (`flexjax/__init__.py`): each layer imports
only from the layers before it, at module level, and the library hides no
import inside a function (which would hide a cycle) except of a dependency
that is optional or platform-bound."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent / "flexjax"

# Lowest first: the order `flexjax/__init__.py` states. The applications stand on the public namespace.
ORDER = ["_version", "_errors", "_files", "_geometry", "_kinematics", "_linalg", "_devices", "_state", "_forcing", "_model",
         "nastran", "aero", "_dynamics", "cases", "control", "loads", "_batch", "_linear", "_design", "campaign",
         "models", "__init__", "_apps", "plots", "cli", "__main__"]
OPTIONAL = {"fcntl", "msvcrt", "pyNastran"}  # imported where they are needed: optional, or one platform's


def _layer(module: str) -> str:
    """`flexjax._model._io` -> `_model`; `flexjax` -> `__init__`."""
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _imports():
    """`(path, module, target, inside a function)` of every import of the package."""
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        module = ".".join(rel.parts).removesuffix(".__init__")
        package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
        tree = ast.parse(path.read_text())
        inside = {id(sub) for node in ast.walk(tree) if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
                  for sub in ast.walk(node)}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                targets = [".".join(base + ([node.module] if node.module else []))]
            elif isinstance(node, ast.ImportFrom):
                targets = [node.module]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for target in targets:
                yield path.relative_to(ROOT.parent), module, target, id(node) in inside


def test_every_layer_is_listed():
    layers = {_layer(m) for _, m, _, _ in _imports()}
    assert layers <= set(ORDER), sorted(layers - set(ORDER))


def test_module_level_imports_follow_the_layer_order():
    wrong = [f"{path}: {target}" for path, module, target, inside in _imports()
             if not inside and target.split(".")[0] == "flexjax" and _layer(module) != _layer(target)
             and ORDER.index(_layer(target)) > ORDER.index(_layer(module))]
    assert not wrong, wrong


def test_no_import_hides_inside_a_function():
    hidden = [f"{path}: {target}" for path, _, target, inside in _imports()
              if inside and target.split(".")[0] not in OPTIONAL]
    assert not hidden, hidden
