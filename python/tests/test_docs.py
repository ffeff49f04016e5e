"""Every ```python block of docs/python.md runs and its assertions hold.

Each block is self-contained and runs in a fresh namespace in a temporary folder; a block
that reads VDBSCAN_DATA is skipped when that variable is unset.
"""
import os
import re

import pytest

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "python.md")


def blocks():
    text = open(DOC, encoding="utf-8").read()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_guide_has_examples():
    assert len(blocks()) >= 4


@pytest.mark.parametrize("index", range(len(blocks())))
def test_example(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = blocks()[index]
    if "VDBSCAN_DATA" in code and not os.environ.get("VDBSCAN_DATA"):
        pytest.skip("VDBSCAN_DATA is not set: real-data example skipped")
    exec(compile(code, f"docs/python.md block {index}", "exec"), {"__name__": "__doc_example__"})
