"""The README's Python snippets run, in order, as a user would paste them (in a scratch folder)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


@pytest.mark.slow  # about 2 minutes: the snippets evaluate planners over 20 episodes
def test_the_readmes_python_snippets_run(tmp_path, monkeypatch):
    blocks = python_blocks()
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__readme__"}
    for number, block in enumerate(blocks):
        # the training snippet's 100 000 steps are a real run; here only the code path is checked, on 300 steps
        code = block.replace(".learn(100_000", ".learn(300")
        try:
            exec(compile(code, f"README.md python block {number + 1}", "exec"), namespace)
        except Exception as error:  # name the block that broke
            raise AssertionError(f"README python block {number + 1} fails:\n{block}") from error
    assert (tmp_path / "route.geojson").exists()
