"""The numbers that docs/regenerate.py writes into the docs are the ones the code computes now."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", ROOT / "docs" / "regenerate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_blocks_are_current(regenerate):
    """Every generated block in README.md and docs/ equals what its generator prints today,
    and the mass split has one (in docs/model.md)."""
    found = set()
    for path in regenerate.documents():
        text = path.read_text()
        found |= {m["name"] for m in regenerate.BLOCK_PATTERN.finditer(text)}
        _, changed = regenerate.regenerate(text)
        assert not changed, f"{path.name}: run python docs/regenerate.py ({', '.join(changed)})"
    assert "mass-split" in found


def test_a_stale_block_is_found_and_rewritten(regenerate):
    text = "intro\n<!-- generated: mass-split -->\nold table\n<!-- end generated: mass-split -->\n"
    new, changed = regenerate.regenerate(text)
    assert changed == ["mass-split"]
    assert "| trunk |" in new and "old table" not in new and new.startswith("intro\n")
    assert regenerate.regenerate(new)[1] == []
    with pytest.raises(KeyError, match="unknown generated block"):
        regenerate.regenerate("<!-- generated: nope -->\nx\n<!-- end generated: nope -->")
