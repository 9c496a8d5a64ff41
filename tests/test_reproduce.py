"""examples/reproduce.sh: the plan is the paper's Table IV, steps resume, the report reads the run folders."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from php_cli.reproduce.__main__ import main
from php_cli.reproduce.plan import FULL, QUICK, make_plan
from php_cli.reproduce.report import summaries, table_driving, write_results
from php_cli.reproduce.steps import ReproduceError, Step, all_steps, check_plan_file, run_steps

ROOT = Path(__file__).resolve().parents[1]


def _variant(plan, name):
    return next(v for v in plan.variants if v.name == name)


def test_the_rows_are_table_iv_and_c_and_d_drive_the_same_network():
    plan = make_plan(FULL)
    rows = {r.key: r for r in plan.rows}
    # The paper's Table IV: A none of TGP/HEF/DLF, B TGP, C TGP+HEF, D TGP+HEF+DLF.
    want = {"A": (False, False, False), "B": (True, False, False), "C": (True, True, False), "D": (True, True, True)}
    for key, row in rows.items():
        if row.name in want:
            v = _variant(plan, row.variant)
            assert (v.tgp, v.hef, row.dlf) == want[row.name], key
    for seed in (1, 2):
        assert rows[f"C-s{seed}"].variant == rows[f"D-s{seed}"].variant == f"D-s{seed}"
        assert _variant(plan, f"e2e-s{seed}").kind == "e2e" and rows[f"e2e-s{seed}"].agent == "e2e"
    assert {"privileged", "autopilot"} <= set(rows)
    assert plan.suites == ("town01", "short", "long", "routes42")


def test_the_commands_switch_what_each_row_lacks(tmp_path):
    plan = make_plan(FULL)
    by_name = {s.name: s for s in all_steps(plan, tmp_path)}
    a, b, d = (by_name[f"train-{n}-s1"].argv for n in "ABD")
    assert "--no-tgp" in a and "--no-hef" in a
    assert "--tgp" in b and "--no-hef" in b
    assert "--tgp" in d and "--hef" in d
    assert "--seed" in d and d[d.index("--seed") + 1] == "1"
    assert by_name["train-D-s2"].argv[by_name["train-D-s2"].argv.index("--seed") + 1] == "2"
    assert "--no-dlf" in by_name["eval-C-s1-short"].argv and "--no-dlf" not in by_name["eval-D-s1-short"].argv
    ckpt = by_name["eval-C-s1-short"].argv
    assert ckpt[ckpt.index("--checkpoint") + 1] == str(tmp_path / "train" / "D-s1" / "best.pt")
    assert "--checkpoint" not in by_name["eval-privileged-long"].argv
    # Every variant trains on the same data, steps and budget: only the switches and the seed differ.
    trains = [s.argv for s in by_name.values() if s.name.startswith("train-") and "e2e" not in s.name]

    def budget(argv):
        return [argv[argv.index(k) + 1] for k in ("--steps", "--batch-size", "--lr", "--preset")] + [argv[2]]

    assert len({tuple(budget(t)) for t in trains}) == 1
    # 4 data steps, 6 trainings, 4 open loops, 10 rows x 4 suites.
    assert len(by_name) == 4 + 6 + 4 + 40


def test_an_unfinished_output_resumes_where_the_command_can_and_is_redone_elsewhere(tmp_path):
    run = tmp_path / "run"
    step = Step("train-x", ("php", "train", "lab", "-o", str(run)), run, resume="train")
    assert step.command()[-1] == str(run)  # nothing there yet
    run.mkdir()
    (run / "config.json").write_text("{}")
    assert step.command()[-1] == "--overwrite"  # started, no checkpoint: redo
    (run / "last.pt").write_bytes(b"x")
    assert step.command()[-1] == "--resume"
    ev = tmp_path / "ev"
    ev.mkdir()
    (ev / "run.json").write_text("{}")
    assert Step("eval-x", ("php", "eval"), ev, resume="eval").command()[-1] == "--resume"
    assert Step("data-x", ("php", "gen-data"), ev).command()[-1] == "--overwrite"


def test_finished_steps_are_skipped_and_a_failed_one_leaves_no_mark(tmp_path):
    steps = [Step(f"s{i}", ("php", "info", str(i)), tmp_path / f"o{i}") for i in range(3)]
    calls = []

    def runner(argv, log):
        calls.append(argv[-1])
        if argv[-1] == "2":
            raise ReproduceError("php info 2: exit code 2")
        return '{"ok": ' + argv[-1] + "}\n"

    with pytest.raises(ReproduceError):
        run_steps(steps, tmp_path, runner=runner)
    assert calls == ["0", "1", "2"]
    assert sorted(p.name for p in (tmp_path / "steps").iterdir()) == ["s0.json", "s1.json"]
    assert json.loads((tmp_path / "steps" / "s1.json").read_text())["result"] == {"ok": 1}
    calls.clear()
    with pytest.raises(ReproduceError):
        run_steps(steps, tmp_path, runner=runner)
    assert calls == ["2"]  # s0 and s1 are done
    assert (tmp_path / "commands.sh").read_text().splitlines() == [
        "php info 0",
        "php info 1",
        "php info 2",
        "php info 2",
    ]


def test_an_output_made_for_another_plan_is_refused(tmp_path):
    check_plan_file(make_plan(QUICK), tmp_path)
    check_plan_file(make_plan(QUICK), tmp_path)  # the same plan: fine
    with pytest.raises(ReproduceError, match="plan.json: made for another plan"):
        check_plan_file(make_plan(FULL), tmp_path)
    r = CliRunner().invoke(main, ["-o", str(tmp_path)])
    assert r.exit_code == 2 and r.output.count("Error: ") == 1 and "plan.json" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]  # nothing else written


def _summary(ds, rc, is_, routes=1, suite_routes=32):
    return {"DS": ds, "RC": rc, "IS": is_, "routes": routes, "suite_routes": suite_routes, "complete": False,
            "infractions": {}, "km_driven": 0.1}  # fmt: skip


def test_the_tables_show_the_seed_mean_and_its_range_from_the_summaries(tmp_path):
    plan = make_plan(replace(FULL, routes=1))  # two seeds, one route of each suite
    check_plan_file(plan, tmp_path)
    for key, (ds, rc, is_) in {
        "D-s1": (40.0, 80.0, 0.5),
        "D-s2": (60.0, 100.0, 0.6),
        "privileged": (100, 100, 1),
    }.items():
        folder = tmp_path / "eval" / key / "short"
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps(_summary(ds, rc, is_)))
    folder = tmp_path / "eval" / "autopilot" / "short"  # two routes where the plan drives one: not counted
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps(_summary(100, 100, 1, routes=2)))
    found = summaries(plan, tmp_path)
    lines = table_driving(plan, found, ("D", "privileged", "autopilot"))
    d = next(line for line in lines if line.startswith("| D |")).split(" | ")
    # short is the second suite; mean of 40 and 60 is 50, RC 90, IS 55 % (0.5 and 0.6).
    assert d[2] == "50.00 [40.00, 60.00] / 90.00 [80.00, 100.00] / 55.00 [50.00, 60.00]"
    assert (
        next(line for line in lines if line.startswith("| privileged |")).split(" | ")[2] == "100.00 / 100.00 / 100.00"
    )
    assert next(line for line in lines if line.startswith("| autopilot |")).split(" | ")[2] == "-"
    path = write_results(tmp_path)
    text = path.read_text()
    assert "87.48" in text and "92.46" in text  # the paper's Table IV beside ours
    assert "## Missing" in text and "eval-D-s1-long" in text
    assert (tmp_path / "figures" / "ds_per_suite.png").stat().st_size > 1000


def test_dry_run_prints_every_command_and_writes_nothing(tmp_path):
    out = tmp_path / "r"
    r = CliRunner().invoke(main, ["--quick", "-o", str(out), "--dry-run"])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    # quick trains one seed: 4 data steps, A, B, D and e2e, 3 open loops, 7 rows x 4 suites.
    assert len(lines) == 4 + 4 + 3 + 28 and all(line.startswith("php ") for line in lines)
    assert not out.exists()


@pytest.mark.skipif(os.environ.get("PHP_SKIP_REPRODUCE") == "1", reason="PHP_SKIP_REPRODUCE=1")
def test_reproduce_quick_runs_end_to_end_and_a_rerun_skips_everything(tmp_path):
    out = tmp_path / "quick"
    cmd = ["bash", str(ROOT / "examples" / "reproduce.sh"), "--quick", "-o", str(out)]
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1500)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = json.loads(proc.stdout.splitlines()[-1])
    assert line["ran"] == 39 and line["skipped"] == 0
    text = (out / "RESULTS.md").read_text()
    assert "## Missing" not in text
    for key in ("A-s1", "B-s1", "C-s1", "D-s1", "e2e-s1", "privileged", "autopilot"):
        for suite in ("town01", "short", "long", "routes42"):
            assert json.loads((out / "eval" / key / suite / "summary.json").read_text())["routes"] == 1
    assert len((out / "commands.sh").read_text().splitlines()) == 39
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert json.loads(again.stdout.splitlines()[-1])["skipped"] == 39


def test_the_stills_record_the_short_route_where_d_and_e2e_differ_most(tmp_path):
    from php_cli.reproduce.steps import stills_route, stills_steps

    plan = make_plan(FULL)
    assert stills_route(tmp_path) is None and stills_steps(plan, tmp_path) == []  # not driven yet
    for key, scores in {"D-s1": [10.0, 80.0, 50.0], "e2e-s1": [10.0, 20.0, 45.0]}.items():
        folder = tmp_path / "eval" / key / "short"
        folder.mkdir(parents=True)
        doc = {"per_route": [{"index": i, "DS": ds} for i, ds in enumerate(scores)]}
        (folder / "summary.json").write_text(json.dumps(doc))
    assert stills_route(tmp_path) == 1  # |80 - 20| = 60 beats 0 and 5
    steps = stills_steps(plan, tmp_path)
    assert [s.name for s in steps] == ["stills-D-s1", "stills-e2e-s1"]
    argv = steps[1].argv
    assert "--record" in argv and argv[argv.index("--routes") + 1] == "1:2" and argv[argv.index("--agent") + 1] == "e2e"
    assert stills_steps(make_plan(QUICK), tmp_path) == []  # quick records nothing
