"""After Ctrl-C stops a local Dask cluster, fk removes the temporary files
its own workers left mid-write (a worker stopped while writing cannot), and
no other process's."""

from __future__ import annotations

import os

from fk_cli.dask_executor import remove_temporaries_of
from fkcore import output


def test_only_the_stopped_workers_temporary_files_are_removed(tmp_path, monkeypatch):
    made = {}
    for pid in (4242, 4343, 99999):
        monkeypatch.setattr(os, "getpid", lambda pid=pid: pid)
        made[pid] = output._temporary_beside(output.resolve(str(tmp_path / "h0.csv")))
        output.PENDING.discard(made[pid])
    monkeypatch.undo()
    names = {pid: os.path.basename(path) for pid, path in made.items()}
    (tmp_path / "h1.csv").write_text("frame,joint,x,y,z\n")                 # a finished output
    (tmp_path / ".notes.4242.txt").write_text("x")                          # not fk's temporary file
    remove_temporaries_of({str(tmp_path), str(tmp_path / "missing")}, {4242, 4343})
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([".notes.4242.txt", "h1.csv", names[99999]])


def test_without_worker_ids_nothing_is_removed(tmp_path):
    (tmp_path / ".h0.csv.12.0123abcd.tmp").write_text("")
    remove_temporaries_of({str(tmp_path)}, set())
    assert [p.name for p in tmp_path.iterdir()] == [".h0.csv.12.0123abcd.tmp"]
