"""Fail unless the installed numpy and jax have the major.minor versions
that a plain `pip install -e .` resolves to in a fresh environment: the
tests must run on the stack a user of the README's install command gets."""

import json
import subprocess
import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

with tempfile.TemporaryDirectory() as tmp:
    report = Path(tmp) / "report.json"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--dry-run", "--ignore-installed",
                    "--report", str(report), "-e", "."], check=True)
    resolved = {item["metadata"]["name"].lower(): item["metadata"]["version"]
                for item in json.loads(report.read_text())["install"]}


def minor(v: str) -> str:
    return ".".join(v.split(".")[:2])


differ = [f"{name}: tested {version(name)}, a plain install gets {resolved[name]}"
          for name in ("numpy", "jax", "jaxlib") if minor(version(name)) != minor(resolved[name])]
print("test stack:", ", ".join(f"{name} {version(name)}" for name in ("numpy", "jax", "jaxlib")))
if differ:
    sys.exit("the tests would run on another stack than the README's install command gives: " + "; ".join(differ))
