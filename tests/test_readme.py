"""The README's Python session runs as written."""

import re
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")


@pytest.mark.slow  # moved to the slow tier: the everyday one stays within its budget
def test_readme_python_block_runs(tmp_path, monkeypatch):
    text = (Path(__file__).parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "the README shows a Python session"
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        namespace: dict = {}
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    assert namespace["batch"].sizes["run"] == 100
    assert (namespace["batch"].status.values == 0).all()
    assert namespace["verdict"].exit_code == 1  # DICE fails belly forward at 200 km
