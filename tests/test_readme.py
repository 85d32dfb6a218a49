"""The Python snippets of the README and the docs pages run, in order, as a user would paste them (in a scratch
folder)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def python_blocks(page):
    return re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), flags=re.S)


@pytest.mark.slow  # minutes: the snippets evaluate planners over 20 episodes
@pytest.mark.parametrize("page, at_least", [("README.md", 4), ("docs/env.md", 1), ("docs/planners.md", 1),
                                            ("docs/fields.md", 1)])
def test_the_python_snippets_run(tmp_path, monkeypatch, page, at_least):
    blocks = python_blocks(page)
    assert len(blocks) >= at_least
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__snippets__"}
    for number, block in enumerate(blocks):
        # the training snippet's 100 000 steps are a real run; here only the code path is checked, on 300 steps
        code = block.replace(".learn(100_000", ".learn(300")
        try:
            exec(compile(code, f"{page} python block {number + 1}", "exec"), namespace)
        except Exception as error:  # name the block that broke
            raise AssertionError(f"{page} python block {number + 1} fails:\n{block}") from error
    if "write_route_geojson" in "".join(blocks):
        assert (tmp_path / "route.geojson").exists()
