"""The README's usage example runs and prints what its comments say."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs(capsys):
    text = README.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    namespace = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    res = namespace["res"]
    np.testing.assert_allclose(np.sort(res.poles.real), [-15, -10], rtol=1e-12)
    assert abs(res.kappa - 1) < 1e-12
    assert abs(res.gain_norm - 12.6069) < 1e-4
    assert namespace["ctrl"].exact and namespace["out"].status == "exact"
    agg = namespace["agg"]
    assert agg.history[-1].log_det <= agg.bound + 1e-9
