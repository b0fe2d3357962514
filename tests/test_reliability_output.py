"""The output folder under hostile conditions: foreign files, edits, a full disk, a lock, debris.

ENOSPC: a 64 KiB tmpfs where the machine lets this process mount one (root in a
container), otherwise writes monkeypatched to raise ENOSPC; both are below.
"""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.output import FOLDER_MARK, MARKER, OutputError, atomic_dir

FAST = ["run", "--realizations", "ideal", "--reference", "sine:pp=10e-6,f=20", "--no-budget", "--quiet",
        "--jobs", "1"]


def _results(out: Path, text: str = "first") -> None:
    with atomic_dir(out) as stage:
        (stage / "summary.json").write_text(text)
        (stage / "traces").mkdir()
        (stage / "traces" / "a.csv").write_text("t\n0\n")


def _one_line(capsys, argv) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


def test_the_manifest_lists_every_file_with_its_hash(tmp_path):
    out = tmp_path / "res"
    _results(out)
    doc = json.loads((out / MARKER).read_text())
    assert doc["folders"] == ["traces"] and set(doc["files"]) == {"summary.json", "traces/a.csv"}
    assert doc["files"]["summary.json"]["size"] == len("first")


@pytest.mark.parametrize("meddle, named", [
    (lambda out: (out / "notes.txt").write_text("x"), "notes.txt"),
    (lambda out: (out / "traces" / "mine.csv").write_text("x"), "traces/mine.csv"),
    (lambda out: (out / "mine").mkdir(), "mine"),
    (lambda out: (out / "summary.json").write_text("edited"), "summary.json (changed since"),
    (lambda out: (out / MARKER).write_text("not json"), "its manifest"),
    (lambda out: (out / MARKER).unlink(), "no manifest"),
])
def test_anything_piezo_smc_did_not_write_is_refused_and_kept(tmp_path, capsys, meddle, named):
    out = tmp_path / "res"
    _results(out)
    meddle(out)
    before = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    code, err = _one_line(capsys, FAST + ["--out", str(out)])
    assert code == 2 and named in err and "did not write" in err, err
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == before


def test_a_second_run_on_the_same_folder_is_refused_while_the_first_holds_it(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as stage:
        (stage / "summary.json").write_text("first")
        with pytest.raises(OutputError, match="being written by another piezo-smc run"):
            with atomic_dir(out):
                pass
    assert (out / "summary.json").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


#: what a killed run's lock and staging folder hold (a process id that is not running)
DEAD = "written by piezo-smc\npid 999999999\nhost elsewhere\n"


def test_debris_of_a_killed_run_is_removed_by_the_next(tmp_path):
    out = tmp_path / "res"
    _results(out)
    (tmp_path / ".res.stage-deadbeef" / "traces").mkdir(parents=True)
    (tmp_path / ".res.stage-deadbeef" / FOLDER_MARK).write_text(DEAD)
    (tmp_path / ".res.stage-deadbeef" / "traces").chmod(0o500)         # read-only subfolder
    (tmp_path / ".res.lock").write_text(DEAD)
    _results(out, "second")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
    assert (out / "summary.json").read_text() == "second"


def test_old_results_killed_between_two_renames_are_put_back(tmp_path):
    out = tmp_path / "res"
    _results(out)
    (out / FOLDER_MARK).write_text(DEAD)                  # the fallback marks the folder, then renames it
    out.rename(tmp_path / ".res.old-12345")               # the moment between the fallback's two renames
    with pytest.raises(RuntimeError):
        with atomic_dir(out):
            assert (out / "summary.json").read_text() == "first"
            raise RuntimeError("this run fails: the restored results must stay")
    assert (out / "summary.json").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_read_only_old_subfolders_are_removed_after_replacement(tmp_path):
    out = tmp_path / "res"
    _results(out)
    (out / "traces").chmod(0o500)
    _results(out, "second")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_unreadable_old_folder_is_one_line(tmp_path, capsys, monkeypatch):
    out = tmp_path / "res"
    _results(out)
    real = Path.iterdir

    def denied(self):
        if self == out:
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real(self)
    monkeypatch.setattr(Path, "iterdir", denied)     # root reads any folder, so chmod 000 proves nothing here
    code, err = _one_line(capsys, FAST + ["--out", str(out)])
    assert code == 2 and f"cannot read output folder {out}: Permission denied" in err


def test_full_disk_by_monkeypatched_writes_is_one_line_and_keeps_the_old(tmp_path, capsys, monkeypatch):
    out = tmp_path / "res"
    _results(out)
    import piezo_smc.compare.run.output as output

    def full(folder):
        raise OSError(errno.ENOSPC, "No space left on device", str(folder / MARKER))
    monkeypatch.setattr(output, "write_manifest", full)
    code, err = _one_line(capsys, FAST + ["--out", str(out)])
    assert code == 2 and f"cannot write results into {out}: No space left on device" in err
    assert (out / "summary.json").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def _tiny_tmpfs(where: Path) -> bool:
    where.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)], check=True,
                       capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return False
    return True


def test_full_disk_on_a_tiny_tmpfs_is_one_line(tmp_path, capsys):
    disk = tmp_path / "disk"
    if not _tiny_tmpfs(disk):
        pytest.skip("this machine does not let the tests mount a tmpfs (the monkeypatched test covers ENOSPC)")
    try:
        code, err = _one_line(capsys, FAST + ["--out", str(disk / "res")])
        assert code == 2 and "No space left on device" in err
        assert sorted(p.name for p in disk.iterdir()) == []
        code, err = _one_line(capsys, FAST + ["--out", str(disk)])
        assert code == 2 and "is a mount point" in err
    finally:
        subprocess.run(["umount", str(disk)], check=False, timeout=10)


@pytest.mark.parametrize("out, text", [
    (".", "is the current folder"),
    ("a" * 250, "the folder name is 250 bytes"),
    ("a" * 300, "the folder name is 300 bytes"),
])
def test_unusable_out_names_are_one_line(tmp_path, capsys, monkeypatch, out, text):
    monkeypatch.chdir(tmp_path)
    code, err = _one_line(capsys, FAST + ["--out", out])
    assert code == 2 and text in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_stdout_on_a_full_device_keeps_the_results(tmp_path):
    out = tmp_path / "res"
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", *FAST, "--out", str(out)], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"piezo-smc: error: cannot write to standard output (No space left on device); the results are in {out}"]
    assert json.loads((out / "summary.json").read_text())["rows"][0]["experiment"] == "custom"


@pytest.mark.slow
def test_concurrent_runs_on_one_folder_never_interleave(tmp_path):
    """Ten pairs of runs started together: each either finishes or is refused in one line; the folder is whole."""
    out = tmp_path / "res"
    for _ in range(10):
        procs = [subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.main", *FAST, "--out", str(out)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for _ in range(2)]
        for p in procs:
            err = p.communicate(timeout=300)[1]
            assert "Traceback" not in err
            assert p.returncode == 0 or (p.returncode == 2 and "being written by another" in err), err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
        doc = json.loads((out / MARKER).read_text())
        assert {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()} == {*doc["files"], MARKER}
    assert os.listdir(out)
