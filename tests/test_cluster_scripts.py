"""examples/cluster/: the SLURM scripts parse, their arrays match their part counts, the driver
chains each array to its merge, and each local mode gives what one run on one machine gives.

The local modes run the very sbatch files at toy size (gen-data: 3 episodes of 2 frames at
32x32 px in 2 shards; eval: the autopilot on routes 0:2 of ``short`` in 2 slices; train: the
``tiny`` preset under torchrun, 2 processes); ``sbatch``, ``srun``, ``scontrol`` and, for the
rendezvous test, ``torchrun`` are stand-ins on PATH that log their arguments.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.dataset.reader import Dataset
from php_cli.label.reader import LabelledDataset
from php_cli.model.checkpoint import load_checkpoint

CLUSTER = Path(__file__).resolve().parents[1] / "examples" / "cluster"
SCRIPTS = sorted(p for p in CLUSTER.iterdir() if p.suffix in (".sh", ".sbatch"))
SUBMIT = CLUSTER / "submit.sh"

# The toy work plan: episode i drives TOWNS[i % 2]; shard I of 2 holds the episodes i % 2 == I.
TOWNS, EPISODES, FRAMES = "figure8,highway", 3, 2
GEN = dict(TOWNS=TOWNS, EPISODES=str(EPISODES), FRAMES=str(FRAMES), SEED="0", GEN_ARGS="--image-size 32")
LABEL_ARGS = "--nd 10 --np 10"


def environment(tmp: Path, **settings: str) -> dict[str, str]:
    """The environment a script runs in: this python's php and torchrun first on PATH, no
    SLURM or cluster settings from outside, ``settings`` on top."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env.update(OMP_NUM_THREADS="1", OUT=str(tmp), **settings)
    return env


def run(args: list[str], env: dict[str, str], timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", *map(str, args)], capture_output=True, text=True, env=env, timeout=timeout)


def stand_ins(bin_dir: Path, log: Path, **bodies: str) -> Path:
    """Executables ``name`` in ``bin_dir`` that append their arguments, one line a call, to
    ``log`` (``name arg|arg|...``), then run ``bodies[name]``."""
    bin_dir.mkdir(parents=True, exist_ok=True)
    for name, body in bodies.items():
        path = bin_dir / name
        path.write_text(f'#!/usr/bin/env bash\n(IFS="|"; echo "{name} $*") >>"{log}"\n{body}\n')
        path.chmod(0o755)
    return bin_dir


def calls(log: Path) -> list[list[str]]:
    return [line.split(" ", 1)[1].split("|") for line in log.read_text().splitlines()]


def episodes_by_key(root: Path) -> dict[tuple, object]:
    """Every episode's frames (a pyarrow table without ``episode_index``) by (town, seed)."""
    d = Dataset(root)
    try:
        out = {}
        for i in d.episode_indexes():
            key = d.episode_key(i)
            out[(key["town"], key["seed"])] = d.episode(i).drop_columns(["episode_index"])
        return out
    finally:
        d.close()


def without_timing(record: dict) -> dict:
    """A route record without what the machine's speed changes (wall time, latency)."""
    return {k: v for k, v in record.items() if k not in ("wall_s", "latency")}


# -- the files --------------------------------------------------------------------------


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_script_is_valid_bash_and_fails_loudly(script):
    done = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    text = script.read_text()
    if script.name != "common.sh":  # sourced by the others, under their options
        assert text.startswith("#!/usr/bin/env bash\n")
        assert "\nset -euo pipefail\n" in text


@pytest.mark.parametrize(("script", "count"), [("gen_data.sbatch", "NUM_SHARDS"), ("eval.sbatch", "NUM_SLICES")])
def test_every_array_range_matches_its_part_count(script, count):
    (array,) = re.findall(r"^#SBATCH --array=(\S+)$", (CLUSTER / script).read_text(), re.M)
    defaults = re.findall(rf'^: "\$\{{{count}:=(\d+)\}}"', (CLUSTER / "common.sh").read_text(), re.M)
    assert len(defaults) == 1, defaults  # the cluster default (the local one, 2, is set on another line)
    assert array == f"0-{int(defaults[0]) - 1}"


def test_only_array_scripts_ask_for_an_array():
    arrays = {p.name for p in SCRIPTS if re.search(r"^#SBATCH --array=", p.read_text(), re.M)}
    assert arrays == {"gen_data.sbatch", "eval.sbatch"}


# -- SLURM, with stand-ins ----------------------------------------------------------------


def test_submit_chains_each_array_to_its_merge(tmp_path):
    log = tmp_path / "calls.log"
    counter = tmp_path / "id"
    counter.write_text("100")
    sbatch = f'n=$(($(cat "{counter}") + 1)); echo $n >"{counter}"; echo "$n;cluster0"'
    bin_dir = stand_ins(tmp_path / "bin", log, sbatch=sbatch)
    env = environment(tmp_path / "out", NUM_SHARDS="3", NUM_SLICES="4", AGENT="php", SUITE_ROUTES="32")
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    env["SBATCH_ARGS"], env["TRAIN_SBATCH"] = "--partition=p1 --account=a1", "--nodes=4"
    done = run([SUBMIT, "all"], env)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "105\n"  # the last job: the eval merge
    jobs = calls(log)
    assert [j[-1] for j in jobs] == [
        str(CLUSTER / name)
        for name in ("gen_data.sbatch", "merge_label.sbatch", "train.sbatch", "eval.sbatch", "eval_merge.sbatch")
    ]
    common = ["--parsable", "--export=ALL", "--kill-on-invalid-dep=yes", "--partition=p1", "--account=a1"]
    out = tmp_path / "out"
    assert jobs[0] == [*common, "--array=0-2", f"--output={out}/logs/%x-%A_%a.out", jobs[0][-1]]
    assert jobs[1] == [*common, "--dependency=afterok:101", f"--output={out}/logs/%x-%j.out", jobs[1][-1]]
    assert jobs[2] == [*common, "--nodes=4", f"--output={out}/logs/%x-%j.out", "--dependency=afterok:102", jobs[2][-1]]
    assert jobs[3][5:7] == ["--array=0-3", f"--output={out}/logs/%x-%A_%a.out"]
    assert jobs[3][7] == "--dependency=afterok:103"
    assert jobs[4][5] == "--dependency=afterok:104"


def test_submit_refuses_more_slices_than_routes_before_submitting(tmp_path):
    log = tmp_path / "calls.log"
    bin_dir = stand_ins(tmp_path / "bin", log, sbatch="echo 1")
    env = environment(tmp_path / "out", NUM_SLICES="3", ROUTES="0:2", SUITE_ROUTES="32")
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    done = run([SUBMIT, "eval"], env)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1] == "cluster: error: NUM_SLICES=3: more slices than the 2 routes"
    assert not log.exists()


def test_an_array_task_refuses_an_array_of_another_size(tmp_path):
    env = environment(tmp_path / "out", NUM_SHARDS="2", CLUSTER_DIR=str(CLUSTER), **GEN)
    env.update(SLURM_ARRAY_TASK_ID="0", SLURM_ARRAY_TASK_COUNT="3", SLURM_ARRAY_TASK_MIN="0", SLURM_ARRAY_TASK_MAX="2")
    done = run([CLUSTER / "gen_data.sbatch"], env)
    assert done.returncode == 1
    assert done.stderr == ("cluster: error: array 0-2 (3 tasks) does not match 2 parts: submit with --array=0-1\n")
    assert not (tmp_path / "out" / "part-0").exists()


def test_train_meets_at_the_first_node_of_the_job(tmp_path):
    log = tmp_path / "calls.log"
    srun = 'while [[ $1 == -* ]]; do shift; done\nfor node in 0 1; do SLURM_NODEID=$node "$@" || exit; done'
    bin_dir = stand_ins(tmp_path / "bin", log, srun=srun, scontrol="printf 'node-a\\nnode-b\\n'", torchrun="")
    env = environment(tmp_path / "out", CLUSTER_DIR=str(CLUSTER), PRESET="tiny", STEPS="7")
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    env.update(SLURM_JOB_ID="123", SLURM_NNODES="2", SLURM_JOB_NODELIST="node-[a-b]", SLURM_GPUS_ON_NODE="4")
    env["SLURM_CPUS_PER_TASK"] = "16"
    done = run([CLUSTER / "train.sbatch"], env)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "out"
    scontrol, srun_call, *torchruns = calls(log)
    assert scontrol == ["show", "hostnames", "node-[a-b]"]
    assert srun_call == ["--ntasks-per-node=1", "--cpus-per-task=16", "--kill-on-bad-exit=1", "bash",
                         str(CLUSTER / "train_node.sh")]  # fmt: skip
    for rank, args in enumerate(torchruns):
        assert args == ["--nnodes", "2", "--nproc-per-node", "4", "--node-rank", str(rank),
                        "--master-addr", "node-a", "--master-port", str(20000 + 123), "-m", "php_cli", "train",
                        f"{out}/labelled", "--preset", "tiny", "--device", "auto", "--workers", "4",
                        "--steps", "7", "-o", f"{out}/train"]  # fmt: skip
    assert len(torchruns) == 2


# -- the local modes against one machine ---------------------------------------------------


@pytest.fixture(scope="module")
def gen_local(tmp_path_factory):
    """``submit.sh --local gen-data`` at toy size: its output folder and the run."""
    out = tmp_path_factory.mktemp("cluster_gen")
    done = run([SUBMIT, "--local", "gen-data"], environment(out, LABEL_ARGS=LABEL_ARGS, **GEN))
    return out, done


def test_gen_data_local_mode_equals_one_run(gen_local, tmp_path):
    out, done = gen_local
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    assert [(x.get("out") or x["path"]) for x in lines] == [f"{out}/part-0", f"{out}/part-1", f"{out}/raw",
                                                            f"{out}/labelled"]  # fmt: skip
    # shard 0 holds episodes 0 and 2 (both figure8), shard 1 episode 1 (highway); 2 frames each
    assert [(x["episodes"], x["frames"]) for x in lines[:3]] == [(2, 4), (1, 2), (3, 6)]
    assert lines[3]["frames"] == EPISODES * FRAMES

    one = tmp_path / "one"
    args = ["--towns", TOWNS, "--episodes", EPISODES, "--frames", FRAMES, "--seed", 0, "--image-size", 32]
    gen = CliRunner().invoke(cli, ["gen-data", *map(str, args), "-o", str(one / "raw")])
    assert gen.exit_code == 0, gen.output
    label = CliRunner().invoke(cli, ["label", str(one / "raw"), *LABEL_ARGS.split(), "-o", str(one / "labelled")])
    assert label.exit_code == 0, label.output

    for kind in ("raw", "labelled"):
        merged, single = episodes_by_key(out / kind), episodes_by_key(one / kind)
        assert sorted(merged) == [("figure8", 0), ("figure8", 2), ("highway", 1)]
        assert sorted(single) == sorted(merged)
        for key, frames in single.items():
            assert frames.equals(merged[key]), (kind, key)
    labelled = LabelledDataset(out / "labelled")  # names its raw dataset, the merged one
    assert labelled.raw.root == out / "raw" and len(labelled) == 6


def test_eval_local_mode_equals_one_run(tmp_path):
    out = tmp_path / "out"
    env = environment(out, AGENT="autopilot", SUITE="short", ROUTES="0:2", LOCAL_PARALLEL="1")
    done = run([SUBMIT, "--local", "eval"], env)
    assert done.returncode == 0, done.stderr
    runs = out / "eval-autopilot-short"
    assert sorted(p.name for p in (runs / "slice-0" / "routes").iterdir()) == ["000.json"]
    assert sorted(p.name for p in (runs / "slice-1" / "routes").iterdir()) == ["001.json"]
    line = json.loads(done.stdout.splitlines()[-1])
    assert (line["out"], line["routes"], line["suite_routes"], line["complete"]) == (str(runs / "all"), 2, 32, False)

    one = tmp_path / "one"
    single = CliRunner().invoke(
        cli, ["eval", "--agent", "autopilot", "--suite", "short", "--routes", "0:2", "-o", str(one)]
    )
    assert single.exit_code == 0, single.output
    for name in ("000.json", "001.json"):
        merged = json.loads((runs / "all" / "routes" / name).read_text())
        alone = json.loads((one / "routes" / name).read_text())
        assert without_timing(merged) == without_timing(alone), name
    merged, alone = (json.loads((d / "summary.json").read_text()) for d in (runs / "all", one))
    for key in ("DS", "RC", "IS", "routes", "towns", "infractions", "ends"):
        assert merged[key] == alone[key], key


def test_train_local_mode_runs_two_processes(gen_local, tmp_path):
    out, _ = gen_local
    run_dir = tmp_path / "run"
    # 4 frames, 1 a process: one epoch is 4 / (1 x 2) = 2 steps with two processes (4 with one)
    env = environment(out, TRAIN_DIR=str(run_dir), PRESET="tiny", TRAIN_ARGS="--epochs 1 --limit 4 --batch-size 1")
    done = run([SUBMIT, "--local", "train"], env)
    assert done.returncode == 0, done.stderr
    assert "train node 0 of 1: 2 processes, " in done.stderr
    (line,) = [json.loads(x) for x in done.stdout.splitlines() if x.startswith("{")]  # rank 0 alone prints
    assert (line["steps"], line["total_steps"], line["frames"], line["finished"]) == (2, 2, 4, True)
    assert load_checkpoint(run_dir / "last.pt")["step"] == 2
