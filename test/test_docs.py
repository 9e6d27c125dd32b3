"""The docs describe the code that exists: names in ARCHITECTURE.md, README size, no history in the docs."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: `name()` or `pkg.name()` (a function or method) and `CamelCase` (a class), inside backticks.
NAME = re.compile(r"`(?:[a-z_]+\.)*([A-Za-z_][A-Za-z0-9_]*)(\(\))?`")


def code_names() -> set[str]:
    """Every function, method, class and attribute-like name defined in repho_ros/ and msg_adapters/."""
    names: set[str] = set()
    pattern = re.compile(
        r"^\s*(?:def|class)\s+([A-Za-z_][A-Za-z0-9_]*)|^\s*self\.([A-Za-z_][A-Za-z0-9_]*)\s*[:=]", re.M
    )
    for folder in ("repho_ros", "msg_adapters"):
        for path in (ROOT / folder).rglob("*.py"):
            for m in pattern.finditer(path.read_text()):
                names.add(m.group(1) or m.group(2))
    return names


def documented_names(text: str) -> set[str]:
    """Functions (`x()`) and classes (`CamelCase`) named in backticks."""
    out = set()
    for m in NAME.finditer(text):
        name, call = m.group(1), m.group(2)
        if call or (name[0].isupper() and any(c.islower() for c in name) and "_" not in name):
            out.add(name)
    return out


def test_documented_names_parse_as_expected():
    text = "`load_any()`, `formats.load_any()`, `Refiner`, `HOISequence`, `SR-F`, `cpu`, `RefineConfig.dual`"
    assert documented_names(text) == {"load_any", "Refiner", "HOISequence"}


def test_architecture_names_only_functions_and_classes_that_exist():
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    named = documented_names(text)
    assert len(named) > 40  # the document does name the API
    # names of rsl_rl, MuJoCo, tensordict, numpy/torch
    missing = sorted(named - code_names() - {"VecEnv", "MjModel", "TensorDict", "Generator"})
    assert missing == []


def test_readme_fits_a_user_readme():
    assert len((ROOT / "README.md").read_bytes()) <= 12 * 1024


def test_docs_tell_what_is_not_who_tried_what_when():
    pattern = re.compile(r"session [0-9]|I stopped|I tried|issue [0-9]", re.I)
    hits = [
        f"{p.relative_to(ROOT)}: {m.group(0)}"
        for p in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
        for m in pattern.finditer(p.read_text())
    ]
    assert hits == []
