"""Atomic writes: no half-written output is ever visible, and a killed writer's leftovers are removed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from reliocc.atomic import atomic_dir, atomic_file, remove_stale_temporaries

ROOT = Path(__file__).resolve().parents[2]


def test_a_failed_write_keeps_the_old_output(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_file(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_a_killed_writers_temporary_folder_is_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "corrupted"
    code = (f"import os, sys; sys.path.insert(0, {str(ROOT)!r}); from reliocc.atomic import atomic_dir\n"
            f"with atomic_dir({str(target)!r}) as tmp:\n"
            "    (tmp / 'frame.png').write_bytes(b'half')\n"
            "    os.kill(os.getpid(), 9)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert done.returncode == -9
    leftovers = [p.name for p in tmp_path.iterdir()]
    assert len(leftovers) == 1 and leftovers[0].startswith(".corrupted.") and leftovers[0].endswith(".tmp")
    assert not target.exists()  # nothing that DVC or the next stage could take for done
    with atomic_dir(target) as tmp:
        (tmp / "frame.png").write_bytes(b"whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupted"]
    assert (target / "frame.png").read_bytes() == b"whole"


def test_a_live_writers_temporary_is_left_alone(tmp_path: Path) -> None:
    target = tmp_path / "metrics.json"
    live = tmp_path / f".metrics.json.{os.getpid()}.abcd.tmp"  # this process: still writing
    dead = tmp_path / ".metrics.json.999999999.abcd.tmp"  # no such process
    other = tmp_path / ".metrics.json-x.1.abcd.tmp"  # another output's name
    for path in (live, dead, other):
        path.write_text("x")
    assert remove_stale_temporaries(target) == [dead]
    assert live.exists() and other.exists() and not dead.exists()
