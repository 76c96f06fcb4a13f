"""Every ```python block of README.md runs as written from the project root."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = re.findall(r"^```python\n(.*?)^```", (ROOT / "README.md").read_text(), flags=re.S | re.M)


def test_the_readme_has_python_blocks() -> None:
    assert len(BLOCKS) >= 2


@pytest.mark.slow
@pytest.mark.parametrize("k", range(len(BLOCKS)), ids=lambda k: f"block{k + 1}")
def test_readme_block_runs(k: int, data_dir: Path, tmp_path: Path) -> None:
    if data_dir.resolve() != (ROOT.parent / "shared" / "data").resolve():
        pytest.skip(f"the README's blocks read ../shared/data, which is not {data_dir}")
    env = os.environ | {"PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                        "TMPDIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", BLOCKS[k]], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
