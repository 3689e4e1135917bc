"""Provenance of results: a result folder being written does not make the source dirty, an edited
source file does."""

from __future__ import annotations

import subprocess
from pathlib import Path

from agents import provenance as prov


def test_dirty_means_a_changed_source_file_not_a_result_being_written(tmp_path: Path, monkeypatch) -> None:
    def git(*args: str) -> None:
        subprocess.run(["git", "-c", "user.email=t@t", "-c", "user.name=t", *args], cwd=tmp_path, check=True,
                       capture_output=True)  # fmt: skip

    (tmp_path / "benchmarks" / "results").mkdir(parents=True)
    (tmp_path / "benchmarks" / "results" / "r.json").write_text("{}")
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "README.md").write_text("")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "init")
    monkeypatch.setattr(prov, "ROOT", tmp_path)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tmp_path, capture_output=True, text=True)
    assert prov.provenance()["commit"] == head.stdout.strip()
    (tmp_path / "benchmarks" / "results" / "r.json").write_text('{"a": 1}')
    assert prov.provenance()["commit"] == head.stdout.strip()
    (tmp_path / "README.md").write_text("notes")
    assert prov.provenance()["commit"] == head.stdout.strip()
    (tmp_path / "code.py").write_text("x = 2\n")
    assert prov.provenance()["commit"] == head.stdout.strip() + "-dirty"


def test_outside_git_there_is_no_commit(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(prov, "ROOT", tmp_path)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))
    assert prov.provenance()["commit"] is None
