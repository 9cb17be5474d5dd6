"""The public surface: every public object has one home, and what stands
on the package (its applications, the benchmarks, the notebooks) reaches
it by public names only."""

import ast
import importlib
import json
import pathlib
import re
import types

ROOT = pathlib.Path(__file__).resolve().parent.parent
PUBLIC = ["flexjax", *(f"flexjax.{name}" for name in ("aero", "campaign", "cases", "control", "loads", "models",
                                                        "nastran", "plots"))]
UTILITIES = {"_errors", "_files", "_devices", "_version"}  # what an application may share with the library


def _exports(namespace: str) -> dict[str, object]:
    module = importlib.import_module(namespace)
    return {name: value for name, value in vars(module).items()
            if not name.startswith("_") and not isinstance(value, types.ModuleType)}


def test_every_public_object_has_one_home():
    homes: dict[int, list[str]] = {}
    for namespace in PUBLIC:
        for name, value in _exports(namespace).items():
            if isinstance(value, (str, int, float, tuple, dict, frozenset)):
                continue  # constants may share a value by chance
            homes.setdefault(id(value), []).append(f"{namespace}.{name}")
    twice = [names for names in homes.values() if len(names) > 1]
    assert not twice, twice


def _private(target: str) -> bool:
    return any(part.startswith("_") for part in target.split(".")[1:])


def test_applications_use_public_names_and_the_utilities():
    wrong = []
    for path in sorted((ROOT / "flexjax" / "_apps").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                continue  # the applications' own modules
            if isinstance(node, ast.ImportFrom) and node.level == 2:
                layer = (node.module or "").split(".")[0]
                if layer not in UTILITIES:
                    wrong.append(f"{path.name}: from ..{node.module}")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("flexjax") and _private(node.module):
                wrong.append(f"{path.name}: from {node.module}")
    assert not wrong, wrong


def _sources():
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        yield path, path.read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        yield path, "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")


def test_benchmarks_and_notebooks_use_public_names():
    private = re.compile(r"\bflexjax(?:\.[a-z]\w*)*\._(?!_)\w+")  # (dunders such as __version__ are public)
    wrong = [f"{path.relative_to(ROOT)}: {m.group(0)}" for path, text in _sources() for m in private.finditer(text)]
    assert not wrong, wrong
