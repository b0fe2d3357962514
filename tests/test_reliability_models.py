"""A vendor model file is data (issue 20, items 5, 6 and 9 of its list): only model cards reach
ngspice, includes stay in the model's folder, and ngspice's first run on a model is in a child
process with a time and memory limit. The hostile files are built here, in tmp_path."""

import os
from pathlib import Path

import pytest

from piezo_smc.circuits import vendor
from piezo_smc.circuits.vendor import VendorModelError, model_cards, vendor_opamp, write_boyle_lib
from piezo_smc.compare.cli.main import main

pytestmark = pytest.mark.ngspice


@pytest.fixture(scope="module")
def boyle_text(tmp_path_factory) -> str:
    return write_boyle_lib(tmp_path_factory.mktemp("lib") / "b.lib").read_text()


def _one_line(capsys, argv) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


def _control(tmp_path: Path, boyle_text: str, witness: Path) -> Path:
    lib = tmp_path / "ctl.lib"
    lib.write_text(boyle_text + f".control\nshell touch {witness}\n.endc\n")
    return lib


@pytest.mark.parametrize("command", [["verify", "--out", "v"], ["run", "--realizations", "analog", "--reference",
                                                                 "sine:pp=10e-6,f=100", "--no-budget", "--out", "r"]])
def test_a_control_block_in_a_model_is_refused_and_never_runs(tmp_path, capsys, monkeypatch, boyle_text, command):
    monkeypatch.chdir(tmp_path)
    witness = tmp_path / "FILE"
    lib = _control(tmp_path, boyle_text, witness)
    code, err = _one_line(capsys, [*command, "--opamp", f"{lib}:TL07X_BOYLE"])
    assert code == 2 and ".control block runs ngspice commands" in err and f"{lib}:" in err, err
    assert not witness.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ctl.lib"]


def test_an_include_outside_the_models_folder_is_refused(tmp_path, capsys, boyle_text):
    lib = tmp_path / "inc.lib"
    lib.write_text(".include /etc/passwd\n" + boyle_text)
    code, err = _one_line(capsys, ["verify", "--out", str(tmp_path / "v"), "--opamp", f"{lib}:TL07X_BOYLE"])
    assert code == 2 and "/etc/passwd is outside the model's folder" in err, err
    sub = tmp_path / "d"
    sub.mkdir()
    (sub / "up.lib").write_text(".include ../../x.lib\n")
    with pytest.raises(VendorModelError, match="outside the model's folder"):
        model_cards(sub / "up.lib")


@pytest.mark.parametrize("text, says", [
    (".include self.lib\n", "a cycle"),
    (".lib self.lib part\n.lib part\n.lib self.lib part\n.endl\n", "a cycle"),
    (".include a.lib\n", "a cycle"),                                   # self.lib -> a.lib -> self.lib
    (".lib other.lib\n", "names no section"),
    (".options klu\n", ".options is not a model card"),
    (".tran 1 1\n", ".tran is not a model card"),
    (".lib a.lib nosuch\n", "has no section 'nosuch'"),
])
def test_recursion_and_cards_that_are_not_model_cards_are_refused(tmp_path, text, says):
    (tmp_path / "a.lib").write_text(".include self.lib\n")
    (tmp_path / "self.lib").write_text(text)
    with pytest.raises(VendorModelError, match=says) as caught:
        vendor_opamp(f"{tmp_path / 'self.lib'}:X")
    assert "\n" not in str(caught.value)


def test_a_model_over_the_size_limit_is_refused_unread(tmp_path, monkeypatch):
    lib = tmp_path / "big.lib"
    lib.write_text("* padding\n" * 1000)
    monkeypatch.setattr(vendor, "MAX_MODEL_BYTES", 5000)
    with pytest.raises(VendorModelError, match="10000 bytes with its includes, over the 5000"):
        vendor_opamp(f"{lib}:X")


def test_includes_beside_the_model_and_a_path_with_a_space_work(tmp_path, boyle_text):
    folder = tmp_path / "vendor models"
    (folder / "parts").mkdir(parents=True)
    (folder / "parts" / "core.lib").write_text(boyle_text)
    (folder / "top.lib").write_text("* TI-style wrapper\n.include 'parts/core.lib'\n.lib \"parts/sec tion.lib\" fast\n")
    (folder / "parts" / "sec tion.lib").write_text(".lib slow\n.model DY D(IS=1e-12)\n.endl\n.lib fast\n"
                                              ".model DZ D(IS=1e-14)\n.endl\n")
    oa = vendor.check_loads(vendor_opamp(f"{folder / 'top.lib'}:TL07X_BOYLE"))
    deck = oa.subckt()
    assert ".model DZ" in deck and ".model DY" not in deck and ".include" not in deck.lower()


def _bomb(tmp_path: Path, levels: int) -> Path:
    """A tiny model that expands to 10**levels resistors (nested subcircuits)."""
    lines = []
    for i in range(levels):
        lines += [f".subckt L{i} a b", *(f"X{j} a b L{i + 1}" for j in range(10)), ".ends"]
    lines += [f".subckt L{levels} a b", "R1 a b 1k", ".ends",
              ".subckt BOMB 1 2 3 4 5", "X1 1 2 L0", "E1 5 0 1 2 1e5", ".ends"]
    lib = tmp_path / "bomb.lib"
    lib.write_text("\n".join(lines) + "\n")
    return lib


def test_a_model_on_which_ngspice_crashes_is_one_line_and_leaves_no_core(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    lib = _bomb(tmp_path, 7)
    monkeypatch.setattr(vendor, "CHECK_MEMORY_BYTES", 1 << 30)    # ngspice's malloc fails: it segfaults
    code, err = _one_line(capsys, ["verify", "--out", "v", "--opamp", f"{lib}:BOMB"])
    assert code == 2 and ("crashed (SIGSEGV)" in err or "ran out of memory" in err), err
    assert sorted(os.listdir(tmp_path)) == ["bomb.lib"]                # no core file, no output


def test_a_model_on_which_ngspice_runs_too_long_is_one_line(tmp_path):
    lib = _bomb(tmp_path, 7)
    with pytest.raises(VendorModelError, match="did not finish with .* within 0.5 s"):
        vendor.sandboxed([f"{lib}:BOMB"], f"{lib}:BOMB", timeout=0.5)


def _allocate(size: int) -> int:
    return len(bytearray(size))


def _pid(_) -> int:
    return os.getpid()


def test_workers_on_a_users_model_run_apart_with_a_memory_limit():
    from piezo_smc.compare.run.executors import LocalExecutor
    limited = LocalExecutor(1, progress=False, memory=1 << 30)
    assert limited.map(_pid, [0]) != [os.getpid()]              # never in this process, even with one job
    with pytest.raises(MemoryError):
        limited.map(_allocate, [2 << 30])
