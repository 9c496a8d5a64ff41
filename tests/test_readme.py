"""The README's set-up commands and CI stay in step."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    blocks = text.split("```bash\n")[1:]
    return [b.split("```")[0].strip() for b in blocks]


def test_readme_starts_with_two_setup_commands():
    text = (ROOT / "README.md").read_text()
    head = text.split("\n## ")[0]
    assert head.count("```bash") == 2
    main, tests = readme_commands()[:2]
    assert "pip install -q torch==2.13.0" in main and "php gen-data" in main
    assert "pytest" in tests


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1].strip() == readme_commands()[1]
