"""Only what piezo-smc wrote is ever removed or replaced (issue 20, items 1-4 of its list).

Each test is one of the issue's reproductions, on `atomic_dir` (what every command writes
through) or on a quick `run`: a change made while a run goes, folders by piezo-smc's names
that piezo-smc did not write, a lock that is a user's file or a symbolic link, and an
`--out` replaced by a symbolic link during the run.
"""

import os
from pathlib import Path

import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.output import FOLDER_MARK, MARKER, OutputError, atomic_dir

FAST = ["run", "--realizations", "ideal", "--reference", "sine:pp=10e-6,f=100", "--seeds", "1", "--no-budget",
        "--quiet", "--jobs", "1"]


def _results(out: Path, text: str = "first") -> None:
    with atomic_dir(out) as stage:
        (stage / "summary.md").write_text(text)


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() else b"/"
            for p in sorted(folder.rglob("*"))}


def _one_line(capsys, argv) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


@pytest.mark.parametrize("meddle", [
    lambda out: (out / "notes.txt").write_text("x\n"),
    lambda out: (out / "summary.md").write_text("first, and my edit\n"),
])
def test_a_change_during_the_run_blocks_the_swap_and_keeps_both(tmp_path, meddle):
    out = tmp_path / "t1"
    _results(out)
    with pytest.raises(OutputError, match="changed during the run") as caught:
        with atomic_dir(out) as stage:
            (stage / "summary.md").write_text("second")
            meddle(out)                                   # the user, while the run simulates
    mine = _tree(out)
    assert (out / MARKER).exists() and mine == _tree(out)
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("t1.new-")]
    assert len(kept) == 1 and str(kept[0]) in str(caught.value)
    assert (kept[0] / "summary.md").read_text() == "second" and not (kept[0] / FOLDER_MARK).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["t1", kept[0].name])
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("name", [".d1.stage-mywork", ".d1.probe.mine", ".d1.old-mine"])
@pytest.mark.parametrize("out_exists", [True, False])
def test_a_folder_by_a_staging_name_that_piezo_smc_did_not_write_is_refused_and_kept(tmp_path, capsys, monkeypatch,
                                                                                      name, out_exists):
    monkeypatch.chdir(tmp_path)
    if out_exists:
        _results(tmp_path / "d1")
    (tmp_path / name).mkdir()
    (tmp_path / name / "thesis.tex").write_text("p\n")
    before = _tree(tmp_path)
    code, err = _one_line(capsys, FAST + ["--out", "d1"])
    assert code == 2 and name in err and "not written by piezo-smc" in err, err
    assert _tree(tmp_path) == before


def test_a_marked_folder_whose_mark_is_a_link_is_refused(tmp_path):
    (tmp_path / "signed").write_text("written by piezo-smc\npid 999999999\nhost x\n")
    (tmp_path / ".res.stage-x").mkdir()
    (tmp_path / ".res.stage-x" / FOLDER_MARK).symlink_to(tmp_path / "signed")
    with pytest.raises(OutputError, match="not written by piezo-smc"):
        with atomic_dir(tmp_path / "res"):
            pass
    assert (tmp_path / ".res.stage-x").is_dir()


def test_a_users_file_in_place_of_the_lock_is_refused_and_kept(tmp_path):
    (tmp_path / ".res.lock").write_text("my notes\n")
    with pytest.raises(OutputError, match="not piezo-smc's lock"):
        with atomic_dir(tmp_path / "res"):
            pass
    assert (tmp_path / ".res.lock").read_text() == "my notes\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".res.lock"]


@pytest.mark.parametrize("dangling", [True, False])
def test_a_symbolic_link_in_place_of_the_lock_is_never_followed(tmp_path, dangling):
    target = tmp_path / "elsewhere" / "target"
    target.parent.mkdir()
    if not dangling:
        target.write_text("keep\n")
    (tmp_path / "w").mkdir()
    (tmp_path / "w" / ".res.lock").symlink_to(target)
    with pytest.raises(OutputError, match="symbolic link"):
        with atomic_dir(tmp_path / "w" / "res"):
            pass
    assert (tmp_path / "w" / ".res.lock").is_symlink()
    assert target.exists() != dangling and (dangling or target.read_text() == "keep\n")


def test_the_lock_is_removed_only_while_it_is_still_this_runs(tmp_path):
    lock = tmp_path / ".res.lock"
    with atomic_dir(tmp_path / "res") as stage:
        (stage / "summary.md").write_text("x")
        assert lock.read_text().startswith(f"written by piezo-smc\npid {os.getpid()}\n")
        lock.unlink()
        lock.write_text("the user's own, made during the run\n")
    assert lock.read_text() == "the user's own, made during the run\n"


def test_out_replaced_by_a_symbolic_link_during_the_run_is_not_swapped(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    work.chmod(0o755)
    out, theirs = work / "res", tmp_path / "theirs"
    _results(out)
    theirs.mkdir()
    (theirs / "data.txt").write_text("theirs\n")
    with pytest.raises(OutputError, match="moved or replaced during the run"):
        with atomic_dir(out) as stage:
            (stage / "summary.md").write_text("second")
            out.rename(work / "moved")
            out.symlink_to(theirs)
    assert (work.stat().st_mode & 0o777) == 0o755
    assert out.is_symlink() and _tree(theirs) == {"data.txt": b"theirs\n"}
    assert (work / "moved" / "summary.md").read_text() == "first"
    assert not any(p.name.startswith(".res.") for p in work.iterdir())


@pytest.mark.parametrize("manifest", ['{"folders": [], "files": {"summary.md": 5}}',
                                      '{"folders": [[]], "files": {}}', "[" * 5000 + "]" * 5000])
def test_a_malformed_manifest_is_one_line(tmp_path, capsys, manifest):
    out = tmp_path / "res"
    _results(out)
    (out / MARKER).write_text(manifest)
    code, err = _one_line(capsys, FAST + ["--out", str(out)])
    assert code == 2 and "its manifest" in err, err


@pytest.mark.slow
def test_the_reproduction_edits_during_a_run_are_kept(tmp_path):
    """The issue's recipe: `run ... --out t1 &`, then `echo x > t1/notes.txt; echo e >> t1/summary.md`."""
    import subprocess
    import sys
    import time
    argv = [sys.executable, "-m", "piezo_smc.compare.cli.entry", *FAST, "--out", str(tmp_path / "t1")]
    assert subprocess.run(argv, capture_output=True, timeout=300).returncode == 0
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not any(p.name.startswith(".t1.stage-") for p in tmp_path.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    (tmp_path / "t1" / "notes.txt").write_text("x\n")
    with open(tmp_path / "t1" / "summary.md", "a") as f:
        f.write("e\n")
    err = proc.communicate(timeout=300)[1]
    assert proc.returncode == 2 and err.count("\n") == 1 and "changed during the run" in err, err
    assert (tmp_path / "t1" / "notes.txt").read_text() == "x\n"
    assert (tmp_path / "t1" / "summary.md").read_text().endswith("e\n")
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("t1.new-")]
    assert len(kept) == 1 and (kept[0] / "summary.json").exists() and (kept[0] / MARKER).exists()


def test_the_two_rename_swap_leaves_nothing_beside(tmp_path, monkeypatch):
    """Where the file system has no exchange: the same result, and no folder left beside `out`."""
    import piezo_smc.compare.run.output as output
    monkeypatch.setattr(output, "_exchange", lambda a, b: False)
    out = tmp_path / "res"
    _results(out)
    _results(out, "second")
    assert (out / "summary.md").read_text() == "second" and not (out / FOLDER_MARK).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_a_run_killed_just_after_the_exchange_leaves_only_marked_folders(tmp_path, monkeypatch):
    import piezo_smc.compare.run.output as output
    out = tmp_path / "res"
    _results(out)
    real = output._exchange

    def killed(a, b):
        real(a, b)
        raise KeyboardInterrupt                  # a second signal: os._exit, no cleanup
    monkeypatch.setattr(output, "_exchange", killed)
    monkeypatch.setattr(output, "_remove", lambda path: None)
    with pytest.raises(KeyboardInterrupt):
        _results(out, "second")
    monkeypatch.undo()
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".res.stage-")]
    assert len(left) == 1 and (left[0] / FOLDER_MARK).exists()        # the old results, marked
    _results(out, "third")                                             # the next run removes them
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
