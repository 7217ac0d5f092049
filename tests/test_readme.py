"""The README's Python code blocks run as pasted, and its quick start names the commands
that .ci/run executes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_has_python_examples():
    assert BLOCKS


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_block_runs(index):
    exec(compile(BLOCKS[index], f"README.md block {index + 1}", "exec"), {})


def test_quick_start_matches_ci():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    test_line = 'pip install -e ".[dev]" && pytest'
    assert test_line in readme and test_line in ci
    assert 'pip install -e ".[all]" && stewart-dyn reproduce' in readme
