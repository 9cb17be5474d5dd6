"""The documentation stays a guide: the generated parts are current, the
README is short and holds the two set-up commands, and no page carries the
project's history (that is `CHANGELOG.md`)."""

import pathlib
import re
import runpy

ROOT = pathlib.Path(__file__).resolve().parent.parent
GENERATE = runpy.run_path(str(ROOT / "docs" / "generate.py"))


def test_generated_docs_are_current():
    """The module table (README, docs/modules.md) and docs/performance.md
    are what `docs/generate.py` makes of the tree and the benchmark records
    now: a new module, folder or record shows up, a missing docstring fails."""
    stale = [str(path.relative_to(ROOT)) for path, text in GENERATE["outputs"]().items()
             if not path.exists() or path.read_text() != text]
    assert not stale, f"out of date: {stale}; run python docs/generate.py"


def test_readme_is_a_short_guide_with_the_two_set_up_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    commands = re.findall(r"^    (python -m pip install .*)$", text, flags=re.M)
    assert commands == ['python -m pip install -e . && flexjax demo --out demo',
                        'python -m pip install -e ".[test]" && python -m pip install --no-deps "pyNastran>=1.4" && '
                        'python -m pytest -q']
    assert commands[1] in (ROOT / ".ci" / "run").read_text().splitlines()  # CI runs what a newcomer runs
    for page in re.findall(r"`(docs/[\w.]+\.md|CHANGELOG\.md)`", text):
        assert (ROOT / page).exists(), page


def test_docs_and_docstrings_carry_no_history():
    """Issue numbers and stops belong to the changelog and the tracker."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    sources = sorted((ROOT / "flexjax").rglob("*.py"))
    pattern = re.compile(r"\bissue \d+|\bbefore issue\b|\bthis stop\b|\bearlier stops?\b", re.I)
    hits = [f"{p.relative_to(ROOT)}: {m.group(0)}" for p in pages + sources for m in pattern.finditer(p.read_text())]
    assert not hits, hits
