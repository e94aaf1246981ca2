from pathlib import Path

from common.interfaces import markdown

DOC = Path(__file__).resolve().parents[2] / "docs" / "interfaces.md"


def test_docs_interfaces_is_generated_from_the_registry():
    assert DOC.read_text() == markdown(), "run `make interfaces` to regenerate docs/interfaces.md"
