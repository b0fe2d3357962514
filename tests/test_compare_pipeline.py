"""The comparison's plumbing: results folder, report, atomic replacement, executors, sweep."""

import dataclasses
import json

import pytest

from piezo_smc.compare.cases import experiments as ex
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.rows import Variant
from piezo_smc.compare.run.comparison import Plan, _work, run_plan
from piezo_smc.compare.run.executors import DaskExecutor, LocalExecutor
from piezo_smc.compare.run.output import atomic_dir
from piezo_smc.compare.run.runner import Batch, Task, run_tasks
from piezo_smc.compare.run.sweep import plan as sweep_plan, run_sweep
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

SHORT = dataclasses.replace(EXPERIMENTS["yannier-fig6"], duration=0.3, startup=0.1)


def test_run_plan_writes_every_artefact(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as stage:
        table = run_plan(Plan([SHORT], ["ideal"], budget=False), stage, LocalExecutor(1, progress=False))
    assert "yannier-fig6" in table
    doc = json.loads((out / "summary.json").read_text())
    assert doc["rows"][0]["realization"] == "ideal" and doc["budget"] == []
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "<table>" in html
    assert (out / "figures" / "yannier-fig6_ideal.png").stat().st_size > 10_000
    assert (out / "traces" / "yannier-fig6_ideal.csv").read_text().startswith("time_s,reference_m")


def toy_experiment(out_dir, scale=1.0):
    """A scripted experiment for the protocol test: one row, one figure, its section."""
    from PIL import Image
    path = out_dir / "toy-1.png"
    Image.new("RGB", (64, 40), "black").save(path)
    return ex.Outcome("toy-1", [{"experiment": "toy-1", "realization": "script", "scale": scale}], [path],
                      f"### toy-1\n\nscale {scale:g}")


def toy_closing(scale=1.0, rows=()):
    return f"### toy closing, scale {scale:g}, {len(rows)} row(s)"


def test_scripted_experiments_run_by_the_protocol(tmp_path, monkeypatch):
    """A scripted experiment of any system runs once with its system's options, into its folder, and
    gets its own report section; no reference-run table or verification when none was selected."""
    from piezo_smc.compare.run import registry
    monkeypatch.setitem(registry.SYSTEMS, "toy", ex.System("toy", "Toy (2024)", "a toy", closing=toy_closing,
                                                           parameters=list))
    plan = Plan([ex.Scripted("toy-1", "toy", toy_experiment)], ["ideal", "analog", "dsp"],
                system_options={"toy": {"scale": 3.0}})
    out = tmp_path / "res"
    with atomic_dir(out) as stage:
        run_plan(plan, stage, LocalExecutor(1, progress=False))
    (row,) = json.loads((out / "summary.json").read_text())["rows"]
    assert row["scale"] == 3.0 and (out / "toy" / "toy-1.png").is_file()
    text = (out / "summary.md").read_text()
    assert text.splitlines()[0].endswith(": Toy (2024)")
    assert "## Toy (2024): a toy" in text and "scale 3" in text and "### toy closing, scale 3, 1 row(s)" in text
    assert "## Findings" not in text and "## Verification" not in text and "analog vs DSP" not in text


def test_failed_run_leaves_old_results(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as stage:
        (stage / "summary.json").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as stage:
            (stage / "summary.json").write_text("half")
            raise RuntimeError("simulation failed")
    assert (out / "summary.json").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["res"]          # no staging folder left


def test_local_pool_keeps_order():
    tasks = [Task(dataclasses.replace(SHORT, duration=0.05, startup=0.01), "ideal", variant=Variant(budget=f"#{i}"))
             for i in range(3)]
    rows = [r for _, r, _ in run_tasks(tasks, LocalExecutor(2, progress=False))]
    assert [r.variant.budget for r in rows] == ["#0", "#1", "#2"]


def test_sweep_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        plan = sweep_plan([50.0, 200.0], [], ["ideal"], PlantParams(), DesignSpec(), {})
        text = run_sweep(plan, DaskExecutor(cluster.scheduler_address, progress=False), tmp_path)
    sweep = json.loads((tmp_path / "sweep.json").read_text())
    assert [r["frequency_hz"] for r in sweep["rows"]] == [50.0, 200.0]
    assert (tmp_path / "sweep_frequency.png").exists() and "| frequency | ideal | 50 |" in text


@pytest.mark.slow
def test_unreachable_scheduler_is_one_line():
    with pytest.raises(ConnectionError, match="cannot reach the Dask scheduler"):
        DaskExecutor("tcp://127.0.0.1:1", progress=False)


def test_output_never_replaces_foreign_files(tmp_path):
    from piezo_smc.compare.run.output import OutputError
    user = tmp_path / "thesis"
    user.mkdir()
    (user / "thesis.tex").write_text("years of work")
    with pytest.raises(OutputError, match="did not write"):
        with atomic_dir(user):
            pass
    assert (user / "thesis.tex").read_text() == "years of work"
    note = tmp_path / "notes.txt"
    note.write_text("keep")
    with pytest.raises(OutputError, match="not a folder"):
        with atomic_dir(note):
            pass
    assert note.read_text() == "keep"
    with pytest.raises(OutputError, match="notes.txt is a file, not a folder"):
        with atomic_dir(note / "res"):
            pass
    (tmp_path / "link").symlink_to(user)
    with pytest.raises(OutputError, match="is a symbolic link"):
        with atomic_dir(tmp_path / "link"):
            pass
    assert (user / "thesis.tex").read_text() == "years of work"


def test_earlier_results_are_replaced(tmp_path):
    out = tmp_path / "res"
    for text in ("first", "second"):
        with atomic_dir(out) as stage:
            (stage / "summary.json").write_text(text)
    assert (out / "summary.json").read_text() == "second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_results_folder_follows_the_umask(tmp_path):
    """mkdtemp stages at 0700; the finished folder is readable as the user's umask allows."""
    import os
    old = os.umask(0o022)
    try:
        with atomic_dir(tmp_path / "res") as stage:
            (stage / "summary.json").write_text("{}")
    finally:
        os.umask(old)
    assert (tmp_path / "res").stat().st_mode & 0o777 == 0o755


def test_a_diverged_run_fails_with_one_line():
    from piezo_smc.compare.run.runner import SimulationFailed, run_task
    plant = PlantParams()
    # within the parameter file's range (a plant out of it is refused when made), but a 1 MHz sensor pole is
    # w h = 31 on the loops' 5 us fixed step, far past RK4's stability bound (2.8)
    plant = dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, bandwidth_hz=1e6))
    exp = dataclasses.replace(EXPERIMENTS["yannier-fig6"], duration=0.01, startup=0.005)
    with pytest.raises(SimulationFailed, match="diverged .* check the parameters"):
        run_task(Task(exp, "ideal", plant))


def test_table_marks_runs_that_did_not_track():
    from piezo_smc.compare.report.findings import markdown_table
    from test_report_layout import row
    rows = [row("custom", "dsp", 0.8, 10e-6), row("custom", "ideal", 50e-9, 10e-6)]      # 8e6 % and 0.5 %
    text = markdown_table(rows)
    assert text.count("**no tracking**") == 2            # the dsp cell and the footnote
    assert "| 50.0 | 0.500 |" in text                    # trailing zeros kept


@pytest.mark.slow
def test_budget_reuses_the_main_run_as_built(tmp_path):
    """The 'as built' budget row is the main table's seed-1 run, not a second simulation of it,
    and no simulation runs twice (ensembles, delay band and budget share their identical runs)."""
    seen = []

    class Counting(LocalExecutor):
        def map(self, fn, items, label=str, what="simulating", more=None):
            items = list(items)
            if fn is _work:                         # the simulations (one or a batch of seeds), beside the side jobs
                seen.extend(t for item in items for t in (item.tasks if isinstance(item, Batch) else [item])
                            if isinstance(t, Task))
            return super().map(fn, items, label, what, more)

    plan = Plan([EXPERIMENTS["yannier-fig6"]], ["dsp"], seeds=2, dsp_seeds=2)
    with atomic_dir(tmp_path / "res") as stage:
        run_plan(plan, stage, Counting(1, progress=False))
    doc = json.loads((tmp_path / "res" / "summary.json").read_text())
    built = next(r for r in doc["budget"] if r["variant"] == "as built")
    assert built["seed"] == 1 and built["change_vs_built_m"] == 0.0
    assert sum(t.variant.budget == "as built" for t in seen) == 0
    idents = [(t.realization, t.plant, t.spec, repr(sorted(t.options.items()))) for t in seen]
    assert len(idents) == len(set(idents))
    # 2 seeds x (default delay + the band's other three delays + the best 10 kHz code, dsp-best) + the budget's
    # variants but 'as built' and 'no compute delay' (the band's delay-0 run on seed 1)
    assert len(seen) == 2 * 5 + len(doc["budget"]) - 2
