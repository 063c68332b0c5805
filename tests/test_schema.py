"""The schema layer: docs/cases.md cannot drift from the doc strings, and imports point one way
(dsph.schema <- dsph.cases <- dsph.config)."""

import ast
import subprocess
import sys
from pathlib import Path

from dsph import schema_doc
from dsph.cases import BUILDERS
from dsph.schema import CORE_SCHEMA

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "cases.md"


def test_committed_docs_cases_md_is_what_the_command_prints_now():
    assert DOCS.read_text() == schema_doc.markdown(), (
        f"docs/cases.md is out of date; run `{schema_doc.COMMAND}` and commit it")


def _sections_of_docs() -> dict[str, str]:
    """'### [section]' heading -> the text up to the next heading."""
    blocks: dict[str, str] = {}
    for chunk in DOCS.read_text().split("\n### [")[1:]:
        name, _, body = chunk.partition("]")
        blocks[name] = body.split("\n## ")[0]
    return blocks


def test_every_key_has_a_doc_string_shown_under_its_section():
    blocks = _sections_of_docs()
    sections = {**CORE_SCHEMA, **{name: cls.SCHEMA for name, cls in BUILDERS.items()}}
    assert set(blocks) == set(sections)
    for section, keys in sections.items():
        for name, key in keys.items():
            assert key.doc.strip(), f"[{section}] {name} has no doc string"
            row = f"| `{name}` |"
            lines = [line for line in blocks[section].splitlines() if line.startswith(row)]
            assert len(lines) == 1, f"[{section}] {name} is not in docs/cases.md"
            assert lines[0].endswith(f"| {schema_doc._cell(key.doc)} |"), (section, name)


def test_derived_keys_are_documented_with_their_builder():
    blocks = _sections_of_docs()
    for name, case_class in BUILDERS.items():
        for (section, key), derived in case_class.DERIVED.items():
            assert derived.doc.strip()
            assert f"Derives [{section}] `{key}`" in blocks[name], (name, section, key)


def _module_level_dsph_imports(path: Path) -> set[str]:
    """dsph modules imported at module level (not under `if TYPE_CHECKING:`, not in a
    function)."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dsph"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("dsph")}
    return found


def test_builders_never_import_config_and_schema_imports_no_dsph_module():
    for path in sorted((ROOT / "dsph" / "cases").glob("*.py")):
        assert "dsph.config" not in _module_level_dsph_imports(path), path.name
    assert _module_level_dsph_imports(ROOT / "dsph" / "schema.py") == set()


def test_importing_the_builders_loads_no_config():
    code = ("import sys, dsph.cases; "
            "print(sorted(m for m in sys.modules if m in ('dsph.config', 'dsph.schema')))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "['dsph.schema']"
