"""The library changes no process-wide state when imported or when it loads a mesh: trimesh's
logger keeps the level the user gave it (vecillus quietens it only while it loads a file)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import json, logging, sys
log = logging.getLogger("trimesh")
log.setLevel(logging.INFO)
before = (log.level, list(log.handlers))
import vecillus
after_import = (log.level, list(log.handlers))
import vecillus.scene as scene
scene.load_scene(sys.argv[1])  # an OBJ: read by trimesh
after_load = (log.level, list(log.handlers))
inside = []
with scene.quiet_trimesh():
    with scene.quiet_trimesh():  # nested (threads loading at once nest the same way)
        inside.append(log.level)
    inside.append(log.level)
print(json.dumps({"before": before[0], "import": after_import[0], "load": after_load[0],
                  "handlers": [len(before[1]), len(after_import[1]), len(after_load[1])],
                  "inside": inside, "final": log.level, "trimesh": "trimesh" in sys.modules}))
"""


@pytest.mark.cli
def test_importing_and_loading_leave_the_trimesh_logger_as_it_was(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    obj = tmp_path / "tetra.obj"  # (STL and plain PLY are read without trimesh)
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")
    out = subprocess.run([sys.executable, "-c", PROBE, str(obj)], capture_output=True, text=True, env=env,
                         check=True, cwd=ROOT)
    got = json.loads(out.stdout)
    assert got["before"] == got["import"] == got["load"] == got["final"] == 20  # logging.INFO
    assert got["handlers"] == [0, 0, 0]
    assert got["trimesh"]  # (the file was read by trimesh)
    assert got["inside"] == [40, 40]  # logging.ERROR while quiet, nested too
    assert out.stderr == ""


def test_quiet_trimesh_drops_warnings_only_while_loading(caplog):
    import logging

    from vecillus.scene import quiet_trimesh

    log = logging.getLogger("trimesh")
    with caplog.at_level(logging.WARNING, logger="trimesh"):
        with quiet_trimesh():
            log.warning("a quirk trimesh worked around")
            log.error("a real failure")
        log.warning("after the load")
        assert log.level == logging.WARNING  # the level caplog set, restored
    messages = [r.getMessage() for r in caplog.records if r.name == "trimesh"]
    assert messages == ["a real failure", "after the load"]
