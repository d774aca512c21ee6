"""uav_rl.files: an atomic write leaves the file the mode a plain write would (the umask's), not mkstemp's 0600."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from uav_rl import files


def test_an_atomic_write_gets_the_umask_mode_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    target = tmp_path / "run" / "path.json"
    files.write_json(target, {"success": True})
    plain = tmp_path / "plain.json"
    plain.write_text("{}")  # what open() makes under this process's umask
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o666 & ~files._umask()
    assert json.loads(target.read_text()) == {"success": True}
    files.write_json(target, {"success": False})  # replaced in place, the same mode
    assert json.loads(target.read_text()) == {"success": False}
    assert sorted(os.listdir(target.parent)) == ["path.json"]
