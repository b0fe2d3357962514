"""One output-folder discipline for every command that writes (issue 31, items 1, 2, 9, 10): codegen's
folder as run's (a manifest, staging and one swap, no links, never `.`), netlists and design --write
replacing only files headed by piezo-smc's mark, and no command writing into a folder another user
owns or may write. Through the command line in subprocesses, as a user sees it.

Full disk: a small tmpfs where this process may mount one (root in a container), and writes
monkeypatched to raise ENOSPC (both, as tests/test_reliability_output.py does).
"""

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from piezo_smc.compare.run.output import MARKER

#: an unprivileged user's id (Debian's nobody) for folders "another user owns"
NOBODY = 65534


def _cli(*args, cwd=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def _refused(done, *words) -> str:
    """The one stderr line of a refusal (exit 2), which must hold `words`."""
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert all(w in lines[0] for w in words), lines[0]
    return lines[0]


def _tree(folder: Path) -> dict[str, tuple]:
    """Every entry under `folder` (links not followed): kind, content or target, mode."""
    out = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        what = os.readlink(p) if p.is_symlink() else p.read_bytes() if p.is_file() else "folder"
        out[p.relative_to(folder).as_posix()] = (what, st.st_mode, st.st_uid)
    return out


@pytest.fixture(scope="module")
def module(tmp_path_factory) -> Path:
    """One codegen folder of the default design (the tests copy it)."""
    out = tmp_path_factory.mktemp("codegen") / "law"
    done = _cli("codegen", "--out", out)
    assert done.returncode == 0, done.stderr
    return out


def _copy(module: Path, where: Path) -> Path:
    import shutil
    shutil.copytree(module, where, symlinks=True)
    return where


def test_codegen_never_writes_through_a_link_inside_its_folder(tmp_path, module):
    victim = tmp_path / "victim.txt"
    victim.write_text("the user's own text\n")
    out = _copy(module, tmp_path / "law")
    (out / "README.md").unlink()
    (out / "README.md").symlink_to(victim)
    before = _tree(out)
    _refused(_cli("codegen", "--out", out), str(out), "README.md (a symbolic link)", "did not write")
    assert victim.read_text() == "the user's own text\n" and _tree(out) == before


@pytest.mark.parametrize("name", ["Makefile", "piezo_law.c"])
def test_codegen_never_replaces_a_users_file_by_its_names(tmp_path, module, name):
    """A user's Makefile in a new folder, and an edited piezo_law.c in an earlier codegen folder."""
    if name == "Makefile":
        out = tmp_path / "mine"
        out.mkdir()
        (out / name).write_text("all:\n\techo my own build\n")
    else:
        out = _copy(module, tmp_path / "law")
        (out / name).write_text((out / name).read_text() + "/* my tuning */\n")
    before = _tree(out)
    _refused(_cli("codegen", "--out", out), name, "did not write")
    assert _tree(out) == before


def test_codegen_into_the_current_folder_is_refused(tmp_path):
    """Even an empty one: the folder is replaced whole, and the user's working folder is not codegen's."""
    _refused(_cli("codegen", "--out", ".", cwd=tmp_path), "is the current folder")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("meddle, says", [
    (lambda out: os.chown(out, NOBODY, NOBODY), f"owned by another user (uid {NOBODY})"),
    (lambda out: out.chmod(0o777), "writable by others (mode 0777)"),
])
def test_codegen_refuses_a_folder_another_user_owns_or_may_write(tmp_path, module, meddle, says):
    """The issue's case: another user's folder with its Makefile linked to a file of the caller (root)."""
    if os.getuid() != 0 and "owned" in says:
        pytest.skip("only root can give a folder to another user")       # CI runs as root in its container
    secret = tmp_path / "secret"
    secret.write_text("root's 0600 file\n")
    secret.chmod(0o600)
    out = tmp_path / "prepared"
    out.mkdir()
    (out / "Makefile").symlink_to(secret)
    meddle(out)
    _refused(_cli("codegen", "--out", out), says)
    assert secret.read_text() == "root's 0600 file\n" and [p.name for p in out.iterdir()] == ["Makefile"]


def test_codegen_replaces_its_own_folder_whole_after_make_check(tmp_path, module):
    """An earlier codegen folder, checked with make: replaced (make check leaves nothing behind)."""
    out = _copy(module, tmp_path / "law")
    assert subprocess.run(["make", "-s", "-C", str(out), "check"], capture_output=True).returncode == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in module.iterdir())
    done = _cli("codegen", "--out", out, "--precision", "float32")
    assert done.returncode == 0, done.stderr
    assert "float32" in (out / "README.md").read_text() and (out / MARKER).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["law"]          # no staging folder or lock left


def test_make_check_builds_its_own_harness_and_never_runs_one_it_finds(tmp_path, module):
    """A planted check_law, newer than the sources, that says PASS: make check must build its own and fail
    on the altered recording."""
    out = _copy(module, tmp_path / "law")
    lines = (out / "recorded.txt").read_text().splitlines()
    adc, x_ref, dac = lines[1000].split()
    lines[1000] = f"{adc} {x_ref} {int(dac) + 1}"
    (out / "recorded.txt").write_text("\n".join(lines) + "\n")
    fake = out / "check_law"
    fake.write_text("#!/bin/sh\necho 'check: 15000 samples; 0 differ: PASS'\n")
    fake.chmod(0o755)
    os.utime(fake, (4e9, 4e9))                                             # newer than every source
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode != 0 and "1 DAC codes differ" in done.stdout and "FAIL" in done.stdout, done.stdout
    assert fake.read_text().startswith("#!/bin/sh")


def test_codegen_with_a_blocking_name_leaves_the_old_folder(tmp_path, module):
    out = _copy(module, tmp_path / "law")
    (out / "recorded.txt").unlink()
    (out / "recorded.txt").mkdir()                                         # a folder by one of its names
    before = _tree(out)
    _refused(_cli("codegen", "--out", out), "recorded.txt", "did not write")
    assert _tree(out) == before


def test_codegen_on_a_full_disk_by_monkeypatched_writes_keeps_the_old_folder(tmp_path, module, capsys, monkeypatch):
    from piezo_smc.compare.cli.main import main
    out = _copy(module, tmp_path / "law")
    before = _tree(out)
    real = Path.write_text

    def full(self, text, *args, **kwargs):
        if self.name == "recorded.txt":                # the module's largest file, written last
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, text, *args, **kwargs)
    monkeypatch.setattr(Path, "write_text", full)
    assert main(["codegen", "--out", str(out), "--precision", "double"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "the old folder is untouched" in err, err
    assert _tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["law"]


def _tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size},mode=0755", "tmpfs", str(where)], check=True,
                       capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return False
    return True


@pytest.mark.slow
def test_codegen_on_a_full_tmpfs_keeps_the_old_folder(tmp_path, module):
    """A 768 KiB disk holds one module (~0.5 MiB, recorded.txt most of it), not its replacement beside it."""
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "768k"):
        pytest.skip("this machine does not let the tests mount a tmpfs (the monkeypatched test covers ENOSPC)")
    try:
        out = disk / "law"
        assert _cli("codegen", "--out", out).returncode == 0
        before = _tree(out)
        _refused(_cli("codegen", "--out", out, "--method", "tustin"), "No space left on device")
        assert _tree(out) == before and sorted(p.name for p in disk.iterdir()) == ["law"]
    finally:
        subprocess.run(["umount", str(disk)], check=False, timeout=10)


def test_netlists_replace_only_their_own_decks(tmp_path):
    """A user's deck by a generated name and a link to a victim: exit 2, both untouched; the user's other
    files (a README) are never touched; its own earlier decks are replaced."""
    out = tmp_path / "decks"
    assert _cli("netlists", "--dir", out).returncode == 0
    (out / "README.md").write_text("my notes\n")
    assert _cli("netlists", "--dir", out).returncode == 0
    assert (out / "README.md").read_text() == "my notes\n"
    victim = tmp_path / "victim.cir"
    victim.write_text("* my own deck\n")
    (out / "block_gain_k.cir").unlink()
    (out / "block_gain_k.cir").symlink_to(victim)
    before = _tree(out)
    _refused(_cli("netlists", "--dir", out), "block_gain_k.cir is a symbolic link")
    assert _tree(out) == before and victim.read_text() == "* my own deck\n"
    (out / "block_gain_k.cir").unlink()
    (out / "block_gain_k.cir").write_text("* my own deck\n")
    _refused(_cli("netlists", "--dir", out), "block_gain_k.cir was not written by piezo-smc")
    assert (out / "block_gain_k.cir").read_text() == "* my own deck\n"


def test_design_write_refuses_a_users_file_before_searching(tmp_path):
    folder = tmp_path / "designs"
    folder.mkdir()
    (folder / "analog-tl07x.toml").write_text("# my own design notes\n")
    _refused(_cli("design", "--write", "--dir", folder, timeout=60), "analog-tl07x.toml was not written by piezo-smc")
    assert [p.name for p in folder.iterdir()] == ["analog-tl07x.toml"]
    assert (folder / "analog-tl07x.toml").read_text() == "# my own design notes\n"


@pytest.mark.parametrize("argv", [
    ["run", "--realizations", "ideal", "--reference", "sine:pp=10e-6,f=20", "--no-budget", "--quiet", "--out"],
    ["verify", "--out"], ["sweep", "--frequencies", "1", "--realizations", "dsp", "--quiet", "--out"],
    ["codegen", "--out"], ["netlists", "--dir"], ["design", "--write", "--dir"],
])
def test_no_command_writes_into_a_folder_others_may_write(tmp_path, argv):
    out = tmp_path / "shared"
    out.mkdir()
    out.chmod(0o775)
    _refused(_cli(*argv, out, timeout=120), f"output {out} is writable by its group (mode 0775)")
    assert list(out.iterdir()) == []
