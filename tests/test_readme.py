"""The README stays true: its ID table is what the code prints, its links resolve inside the repository,
and every ```python snippet runs on its own (each in a fresh namespace: a reader may paste any one alone)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from muse_envs.docs import ids_table

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_id_table_is_the_generated_one():
    m = re.search(r"<!-- ids-table:start -->\n(.*?)\n<!-- ids-table:end -->", README, re.S)
    assert m, "README lost its ids-table markers"
    assert m.group(1) == ids_table(), "README's ID table is stale: paste `python -m muse_envs.docs` between the markers"


def test_readme_needs_nothing_outside_the_repository():
    assert "../shared" not in README and "/work/" not in README
    for link in re.findall(r"\]\(([^)#]+)\)", README):
        if not link.startswith("http"):
            assert (ROOT / link).exists(), link
    assert (ROOT / "docs" / "ARCHITECTURE.md").is_file()


def test_readme_python_snippets_run(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert len(blocks) >= 5
    monkeypatch.chdir(tmp_path)  # RecordVideo writes videos/ here
    for k, code in enumerate(blocks):
        namespace: dict = {"__name__": "__readme__"}  # its own: a block must carry its imports
        try:
            exec(compile(code, f"README.md python block {k}", "exec"), namespace)
        except Exception as e:  # noqa: BLE001 - name the block that broke
            raise AssertionError(f"README python block {k} fails: {e!r}\n{code}") from e
    assert list((tmp_path / "videos").glob("*.mp4"))
