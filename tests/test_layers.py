"""The layers contract (pyproject.toml, [tool.importlinter]): it holds, and it covers every module."""

import pathlib
import shutil
import subprocess
import sys
import tomllib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _layers() -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    main = next(c for c in config["contracts"] if c["name"] == "quadgait's layers")
    return [name.strip() for layer in main["layers"] for name in layer.split("|")]


def test_every_module_of_the_package_sits_in_a_layer():
    layers = _layers()
    modules = []
    for path in (ROOT / "quadgait").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) > 1:
            modules.append(".".join(parts))
    unplaced = [m for m in modules if not any(m == layer or m.startswith(layer + ".") for layer in layers)]
    assert not unplaced, f"modules in no layer of pyproject.toml's contract: {unplaced}"


@pytest.mark.skipif(shutil.which("lint-imports") is None, reason="import-linter is not installed (pip install -e '.[test]')")
def test_the_layers_contract_is_kept():
    """No module imports from a layer above its own, inside functions too (import-linter counts those)."""
    done = subprocess.run(["lint-imports", "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                          env={"PATH": str(pathlib.Path(sys.executable).parent) + ":/usr/bin:/bin"})
    assert done.returncode == 0, done.stdout[-3000:]
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    assert f"{len(contracts)} kept, 0 broken" in done.stdout
