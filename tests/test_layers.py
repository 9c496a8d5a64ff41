"""Which package may import which: the labeller never imports the exporter, the drawing package nothing of php_cli.

The pipeline runs world -> sensors -> gen -> label -> model -> drive -> evaluate / export;
a package may import the ones before it. Imports are read with ``ast`` from every module
(those inside functions too), so a lazy import counts like one at the top.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(package: str) -> dict[str, set[str]]:
    """Module path (relative to the repo) -> the absolute names of the modules it imports, for every
    module of ``package`` (e.g. ``"php_cli.label"``)."""
    folder = ROOT.joinpath(*package.split("."))
    found = {}
    for path in sorted(folder.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        names = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative: from the module's package, one level up per extra dot
                    base = parts if is_package else parts[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module
                names.add(module)
                names.update(f"{module}.{a.name}" for a in node.names)  # `from php_cli import export`
        found[str(path.relative_to(ROOT))] = names
    return found


def offenders(package: str, forbidden: str) -> list[str]:
    """``module: name`` for every import of ``forbidden`` (or anything in it) by a module of ``package``."""
    return [
        f"{module}: {name}"
        for module, names in imported_modules(package).items()
        for name in sorted(names)
        if name == forbidden or name.startswith(forbidden + ".")
    ]


def test_label_never_imports_export():
    assert imported_modules("php_cli.label")  # the modules were found
    assert offenders("php_cli.label", "php_cli.export") == []


def test_draw_imports_nothing_of_php_cli_but_itself():
    found = imported_modules("php_cli.draw")
    assert found
    bad = [f"{m}: {n}" for m, names in found.items() for n in sorted(names) if n.split(".")[0] == "php_cli"]
    assert [b for b in bad if not b.split(": ")[1].startswith("php_cli.draw")] == []


def test_the_check_sees_every_kind_of_import(tmp_path, monkeypatch):
    """A top-level, a lazy, a from-package and a relative import of export are each found."""
    pkg = tmp_path / "php_cli" / "label"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("import php_cli.export.figure\n")
    (pkg / "b.py").write_text("def f():\n    from php_cli.export.frame_view import tile\n")
    (pkg / "c.py").write_text("from php_cli import export\n")
    (pkg / "d.py").write_text("from ..export import run\n")
    (pkg / "e.py").write_text("from php_cli.exporter import x\nfrom . import config\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert sorted({o.split(":")[0] for o in offenders("php_cli.label", "php_cli.export")}) == [
        "php_cli/label/a.py",
        "php_cli/label/b.py",
        "php_cli/label/c.py",
        "php_cli/label/d.py",
    ]
