"""The numba cache never serves stale engine code (STYLE.md, the compiled engine).

numba keys a cached function on its own file; the engine keys every function on a hash
of all files of ``slipslide/engine``. Here a copy of the package is run in fresh
processes: the second run loads the loop from the cache, and after an edit to a kernel
that the loop calls from another file the result changes, as it must.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import slipslide

SCRIPT = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from synthetic import AXLE, counts_from_distance, with_ramp
from slipslide import Settings, compensate_axle
from slipslide.engine.loop import run_axle

speed = np.full(6000, 6.0)
wheel = speed.copy()
k = np.arange(200)
wheel[3000:3200] += np.sin(np.pi * k / 200) * (1 + 0.4 * np.sin(8 * np.pi * k / 200))
speed, wheel, _ = with_ramp(speed, wheel)
d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * 0.01])
r = compensate_axle(counts_from_distance(d), AXLE, settings=Settings(onset="search-back"))
print(json.dumps({
    "accepted": [bool(e.accepted) for e in r.events],
    "distance": float(r.distance_m[-1]),
    "hits": int(sum(run_axle.stats.cache_hits.values())),
}))
"""


def _run(root: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(cache)}
    tests = Path(__file__).resolve().parent
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tests)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_an_edit_to_a_called_kernel_changes_the_result_in_a_fresh_process(tmp_path):
    package = Path(slipslide.__file__).resolve().parent
    root = tmp_path / "src"
    shutil.copytree(package, root / "slipslide", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(root, cache)
    assert any(first["accepted"]), "the log should hold an accepted interval"
    again = _run(root, cache)
    assert again["hits"] > 0, "a second fresh process loads the loop from the cache"
    assert again == {**first, "hits": again["hits"]}
    # refuse every interval in Step 5; the function is called by loop.py, another file
    kernel = root / "slipslide" / "engine" / "compensator.py"
    text = kernel.read_text()
    assert text.count("    return _ACCEPTED\n") == 1
    kernel.write_text(text.replace("    return _ACCEPTED\n", "    return _TOO_LONG\n"))
    edited = _run(root, cache)
    assert edited["hits"] == 0, "the edit starts a fresh cache"
    assert not any(edited["accepted"])
    assert edited["distance"] != first["distance"]


def test_the_cache_key_covers_every_engine_file(tmp_path):
    from slipslide.engine import _cache

    folder = tmp_path / "engine"
    folder.mkdir()
    (folder / "a.py").write_text("x = 1\n")
    before = _cache.source_hash(folder)
    (folder / "fusion.py").write_text("y = 2\n")  # a new file of any name counts
    added = _cache.source_hash(folder)
    (folder / "fusion.py").write_text("y = 3\n")
    assert len({before, added, _cache.source_hash(folder)}) == 3
    assert _cache.cache_dir().name.endswith(_cache.SOURCE_HASH[:20])
