"""The README and docs/: the Quick start holds two commands, and every relative link and image resolves."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_quick_start_is_two_commands():
    text = (ROOT / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    commands = [line for line in block.strip().splitlines() if line.strip()]
    assert commands == ['pip install -e ".[test]" && quadgait demo', "pytest"]


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_relative_links_resolve(page):
    missing = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#", 1)[0]).resolve()
        if not path.exists():
            missing.append(target)
    assert not missing, f"{page.name}: links to missing files: {missing}"


def test_no_page_cites_the_design_notes():
    """The project's docs state its readings (docs/model.md); DESIGN.md is not part of it."""
    for path in [*PAGES, *sorted((ROOT / "quadgait").rglob("*.py"))]:
        assert "DESIGN.md" not in path.read_text(), path


def _readme_demo_counts() -> dict[str, int]:
    text = " ".join((ROOT / "README.md").read_text().split())
    quoted = text.split("On MuJoCo C: ", 1)[1].split(" (a test", 1)[0]
    return {name: int(n) for name, n in re.findall(r"(\w+) (\d+)", quoted)}


@pytest.mark.slow
def test_the_readme_demo_counts_are_a_fresh_runs(tmp_path, capsys):
    """The demo's gait counts the README quotes are what `quadgait demo --engine mujoco` prints now
    (MuJoCo C: deterministic on one machine), and what experiments/readme_numbers.py recorded."""
    import json

    from quadgait.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["demo", "--engine", "mujoco", "--out", str(tmp_path / "demo"), "--quiet"])
    assert stop.value.code in (0, None)
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("gaits: "))
    fresh = {name: int(n) for name, n in re.findall(r"(\w+) (\d+)", line[len("gaits: "):])}
    assert _readme_demo_counts() == fresh
    recorded = json.loads((ROOT / "docs" / "readme_numbers.json").read_text())
    assert recorded["demo_mujoco"]["counts"] == fresh
