"""Tests of the documentation in ``docs/``.

* The Sphinx build (MyST pages, numpydoc API reference) passes with warnings as errors, so a
  broken cross-reference, a malformed page or a docstring that no longer renders fails here.
* Every test that ``docs/theory/departures.md`` cites as ``tests/<file>.py::<name>`` exists
  (checked with ``ast``, no import), and every departure that is not marked *planned* cites at
  least one: the page cannot silently point at renamed or deleted tests.
* Every ``python`` code block of the pages runs, in a fresh interpreter that imports the tree
  under test (``tests/conftest.py`` puts it on ``PYTHONPATH``).
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
DEPARTURES = DOCS / "theory" / "departures.md"

#: ``tests/test_x.py::test_name`` or ``tests/test_x.py::TestClass::test_name``.
CITATION = re.compile(r"tests/(test_\w+\.py)::(\w+(?:::\w+)?)")
#: A fenced python block of a MyST page.
PY_BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


# myst-parser 5 still uses Sphinx APIs that Sphinx 9 deprecates; not our warnings.
@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_sphinx_build_has_no_warnings(tmp_path, capsys):
    from sphinx.cmd.build import build_main

    status = build_main(["-W", "--keep-going", "-b", "html", "-q", str(DOCS),
                         str(tmp_path / "html")])
    err = capsys.readouterr().err
    assert status == 0, err
    for page in ("index", "api", "theory/departures", "theory/frames", "theory/hybrid",
                 "theory/parameters", "theory/saturation", "guide/cli"):
        assert (tmp_path / "html" / f"{page}.html").is_file(), page


def _defined_tests(path: Path) -> set[str]:
    """Names of test functions in a test module: ``f`` and ``Class::method``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            names.add(node.name)
        elif isinstance(node, ast.ClassDef):
            names.update(f"{node.name}::{m.name}" for m in node.body
                         if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)))
    return names


def _sections(text: str) -> dict[str, str]:
    """``## D<n> ...`` sections of the departures page: heading -> body."""
    parts = re.split(r"^## (D\d+\b.*)$", text, flags=re.MULTILINE)
    return dict(zip(parts[1::2], parts[2::2]))


@pytest.mark.parametrize("page, least", [(DEPARTURES, 10),
                                         (DOCS / "theory" / "saturation.md", 2)])
def test_theory_pages_cite_existing_tests(page, least):
    text = page.read_text(encoding="utf-8")
    cited = CITATION.findall(text)
    assert len(cited) >= least
    defined: dict[str, set[str]] = {}
    missing = []
    for fname, name in cited:
        path = ROOT / "tests" / fname
        if not path.is_file():
            missing.append(f"tests/{fname} (no such file)")
            continue
        if fname not in defined:
            defined[fname] = _defined_tests(path)
        if name not in defined[fname]:
            missing.append(f"tests/{fname}::{name}")
    assert not missing, f"{page.name} cites tests that do not exist: {missing}"


def test_every_implemented_departure_cites_a_test():
    sections = _sections(DEPARTURES.read_text(encoding="utf-8"))
    numbers = [int(re.match(r"D(\d+)", h).group(1)) for h in sections]
    assert numbers == list(range(1, len(numbers) + 1)), numbers  # D1, D2, ... in order
    assert len(numbers) >= 9
    for heading, body in sections.items():
        if "planned" in heading.lower():
            continue
        assert CITATION.search(body), f"{heading!r} cites no test"
        for field in ("**Printed.**", "**Code", "**Tests.**"):
            assert field in body, (heading, field)


def test_docs_never_point_to_the_internal_design_notes():
    for path in DOCS.rglob("*"):
        if path.suffix in (".md", ".rst", ".py"):
            assert "DESIGN" not in path.read_text(encoding="utf-8"), path


def _snippets() -> list:
    out = []
    for page in sorted(DOCS.rglob("*.md")):
        for i, m in enumerate(PY_BLOCK.finditer(page.read_text(encoding="utf-8"))):
            out.append(pytest.param(m.group(1), id=f"{page.relative_to(DOCS)}-{i}"))
    return out


@pytest.mark.parametrize("code", _snippets())
def test_page_snippet_runs(code, tmp_path):
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, check=False,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr[-3000:]
