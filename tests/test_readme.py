"""The README's Python example runs as written and shows what it claims."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs_and_tracks(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README.md has no python example"
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)  # our own README
    run = scope["run"]
    m = run.metrics
    # the worst-vertex plant is tracked inside the guaranteed layer (G1, G2)
    assert m.max_s_over_phi <= 1.0
    assert np.all(m.max_error <= m.error_bound)
    assert (tmp_path / "run.npz").is_file()
    out = capsys.readouterr().out
    assert "rho(C)" in out and "verification" in out and "guarantee monitor" in out
