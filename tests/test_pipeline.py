"""The benchmark pipeline's smoke configuration, end to end (about a minute on 2 cores).

It checks the results table (rows and metrics in range), the DAgger round (LSP trials driven
by the first model, and the evaluated model fine-tuned from it on both datasets), that a rerun
of the finished workflow does nothing, that removing one eval output reruns only that job
(and the table), and that an interrupted training job resumes its last epoch's checkpoint.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SNAKEMAKE = shutil.which("snakemake", path=str(Path(sys.executable).parent)) or shutil.which("snakemake")

pytestmark = pytest.mark.skipif(SNAKEMAKE is None, reason="snakemake is not installed (pip install -e .[pipeline])")


def snakemake(out: Path, *args, env: dict | None = None, cores: str | None = "2"):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}", **(env or {}))
    command = [SNAKEMAKE, "-s", str(ROOT / "pipelines" / "Snakefile"), "--configfile",
               str(ROOT / "pipelines" / "config" / "smoke.yaml"), "--config", f"out={out}",
               *(["-c", cores] if cores else []), "--directory", str(out.parent), *args]
    return subprocess.run(command, capture_output=True, text=True, env=env, cwd=out.parent)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("pipeline") / "smoke"
    result = snakemake(out)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


def planned_rules(result) -> list[str]:
    """Rule names a dry run would execute (from its job-stats table)."""
    rules, table = [], False
    for line in result.stdout.splitlines():
        parts = line.split()
        if parts[:2] == ["job", "count"]:
            table = True
            continue
        if table and parts and parts[0] == "total":
            break
        if table and len(parts) == 2 and parts[1].isdigit():
            rules += [parts[0]] * int(parts[1])
    return rules


def test_table_has_every_row_with_metrics_in_range(smoke):
    rows = json.loads((smoke / "results" / "table1.json").read_text())
    kinds = {(row["planner"], row["map"]) for row in rows}
    assert kinds == {("optimistic", "built"), ("optimistic", "oracle"), ("lsp", "built"), ("lsp", "oracle"),
                     ("known", "known"), ("lsp-truth", "built")}
    # The lsp-truth run takes P_S from the labeller and R_S / R_E from the pipeline's model.
    partial = next(row for row in rows if row["planner"] == "lsp-truth")
    assert partial["name"] == "LSP, true P_S" and partial["truth"] == ["ps"]
    run = json.loads((smoke / "results" / "lsp-true-ps" / "run.json").read_text())
    assert run["config"]["truth"] == ["ps"] and run["config"]["model"].endswith("model.pt")
    for row in rows:
        assert row["episodes"] == 2
        for metric in ("success", "spl", "softspl"):
            assert 0.0 <= row[metric] <= 100.0
            low, high = row[f"{metric}_ci"]
            assert low <= row[metric] <= high
        assert row["spl"] <= row["success"] + 1e-9  # SPL is success weighted by efficiency
    # The known-map planner reaches every goal (its local planner passes every door).
    assert next(row for row in rows if row["planner"] == "known")["success"] == 100.0
    assert "| Optimistic |" in (smoke / "results" / "table1.md").read_text()
    assert (smoke / "results" / "table1.png").stat().st_size > 1000
    assert (smoke / "model.pt").exists()


def test_the_dagger_round_fine_tunes_the_first_model_on_its_own_trials(smoke):
    import hashlib

    import torch

    from navkit.artifacts import open_artifact

    first = smoke / "round0" / "model.pt"
    first_sha = hashlib.sha256(first.read_bytes()).hexdigest()
    lsp_sets = sorted((smoke / "data-lsp").glob("*/*.zarr"))
    assert {p.parent.name for p in lsp_sets} == {"train", "val"}
    for path in lsp_sets:
        with open_artifact(path, "dataset") as artifact:
            params = artifact.attrs["params"]
        assert params["planner"] == "lsp" and params["model_sha256"] == first_sha and params["seed"] == 1
    final = torch.load(smoke / "model.pt", map_location="cpu", weights_only=True)
    assert final["training"]["init"]["sha256"] == first_sha
    trained_on = {Path(p).parent.parent.name for p in final["datasets"]}
    assert trained_on == {"data", "data-lsp"}
    # The LSP evals read the fine-tuned model (tuned, with its weights unchanged), not the first one.
    run = json.loads((smoke / "results" / "lsp-built" / "run.json").read_text())
    assert Path(run["config"]["model"]).resolve() == (smoke / "tuned" / "model.pt").resolve()
    tuned = torch.load(smoke / "tuned" / "model.pt", map_location="cpu", weights_only=True)["state_dict"]
    fine = torch.load(smoke / "model.pt", map_location="cpu", weights_only=True)["state_dict"]
    assert all(torch.equal(tuned[key], fine[key]) for key in fine)


def test_the_tune_step_chooses_the_settings_on_validation_episodes_and_the_evals_use_them(smoke):
    from navkit.model import load_checkpoint
    from navkit.pointnav import read_episodes
    from navkit.stages.tune import choose

    model, _ = load_checkpoint(smoke / "tuned" / "model.pt", device="cpu")
    record = model.planner_tuning
    # smoke.yaml: ps_bias [1, 2] on the validation scene's 2 episodes, with the oracle map.
    assert [row["settings"] for row in record["candidates"]] == [{"ps_bias": 1.0}, {"ps_bias": 2.0}]
    assert record["map"] == "oracle" and all(row["episodes"] == 2 for row in record["candidates"])
    assert model.planner_settings == record["candidates"][choose(record["candidates"])]["settings"]
    assert model.planner_settings["ps_bias"] in (1.0, 2.0)
    scenes = {e["scene_id"] for e in read_episodes(smoke / "episodes" / "val.json.gz", validate=False)}
    val = (smoke / "scenes" / "val.txt").read_text().split()
    assert scenes and all(any(name in scene for name in val) for scene in scenes)
    for run in ("lsp-built", "lsp-oracle"):
        summary = json.loads((smoke / "results" / run / "summary.json").read_text())
        assert summary["from_model"] == ["ps_bias"]
        assert all(summary[key] == value for key, value in model.planner_settings.items())


def test_rerun_of_a_finished_workflow_does_nothing(smoke):
    result = snakemake(smoke, "--dry-run")
    assert result.returncode == 0, result.stderr[-2000:]
    assert planned_rules(result) == []
    assert "Nothing to be done" in result.stdout + result.stderr


def test_removing_one_eval_output_reruns_only_that_job(smoke):
    (smoke / "results" / "lsp-oracle" / "summary.json").unlink()
    result = snakemake(smoke, "--dry-run")
    assert result.returncode == 0, result.stderr[-2000:]
    assert sorted(planned_rules(result)) == ["all", "eval", "table"]
    assert "lsp-oracle" in result.stdout


def test_a_changed_scenes_block_reruns_the_suite_and_what_follows(smoke):
    # Another seed is another suite: scenes, episodes, labels, the model and every eval are stale.
    result = snakemake(smoke, "--dry-run", "--config", f"out={smoke}",
                       "scenes={count: 3, split: [1, 1, 1], seed: 8, style: apartment}")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    planned = planned_rules(result)
    assert "scenes" in planned and "episodes" in planned and planned.count("eval") == 6, planned
    # The configuration's own blocks given on the command line (where Snakemake passes them as
    # text) are the same suite and the same runs: no job more than without them, and no type error.
    baseline = planned_rules(snakemake(smoke, "--dry-run"))  # an earlier test removed one eval's summary
    result = snakemake(smoke, "--dry-run", "--config", f"out={smoke}",
                       "scenes={count: 3, split: [1, 1, 1], seed: 7, style: apartment}", "eval={workers: 1, limit: 2}",
                       "train={epochs: 1, batch_size: 4}")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "scenes" not in baseline and planned_rules(result) == baseline
    # Another navkit (a moved checkout, another environment) is not another suite.
    result = snakemake(smoke, "--dry-run", "--config", f"out={smoke}", "navkit=/elsewhere/bin/navkit")
    assert result.returncode == 0 and "scenes" not in planned_rules(result), result.stdout[-2000:]


def test_snakemake_runs_the_navkit_of_its_own_environment_without_it_on_path(smoke):
    env = dict(os.environ, PATH="/usr/bin:/bin")
    command = [SNAKEMAKE, "-s", str(ROOT / "pipelines" / "Snakefile"), "--configfile",
               str(ROOT / "pipelines" / "config" / "smoke.yaml"), "--config", f"out={smoke}", "-c", "1",
               "--directory", str(smoke.parent), "--dry-run", "--printshellcmds", "--forcerun", "table"]
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=smoke.parent)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert f"{Path(sys.executable).parent / 'navkit'} report" in result.stdout


def test_a_dry_run_before_anything_exists_plans_the_evals(tmp_path):
    """A user's first `snakemake -n`: the evals wait on the scenes checkpoint yet still print."""
    result = snakemake(tmp_path / "fresh", "--dry-run", "--printshellcmds")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "navkit eval --planner optimistic" in result.stdout
    assert not (tmp_path / "fresh").exists()


def test_a_run_with_ps_noise_and_the_lsp_bounds_passes_them_to_eval(smoke):
    result = snakemake(smoke, "--dry-run", "--printshellcmds", "--config", f"out={smoke}",
                       "runs={noisy: {planner: lsp-truth, oracle_map: true, ps_noise: 2.5, max_detour: 0.0, "
                       "fallback_after: 3, max_re: 20, ps_bias: -1.5}, once: {planner: lsp, oracle_map: true, estimate_once: true}}")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    command = next(line for line in result.stdout.splitlines() if "eval --planner lsp-truth" in line)
    assert "--ps-noise 2.5" in command and "--max-detour 0.0" in command and "--oracle-map" in command
    assert "--fallback-after 3" in command and "--max-re 20" in command
    assert "--ps-bias -1.5" in command
    assert "results/noisy" in command and "--estimate-once" not in command
    once = next(line for line in result.stdout.splitlines() if "eval --planner lsp " in line)
    assert "--estimate-once" in once and "results/once" in once


def test_an_interrupted_training_job_resumes_its_checkpoint(smoke):
    # Last in the file: it retrains the first model, which leaves the jobs below it out of date.
    import re

    import torch

    first = smoke / "round0" / "model.pt"

    def work_folder(*args) -> Path:
        dry = snakemake(smoke, str(first), "--dry-run", "--printshellcmds", "--forcerun", "train", *args)
        assert dry.returncode == 0, dry.stdout[-2000:] + dry.stderr[-2000:]
        return Path(re.search(r"-o (\S+)/model\.pt --resume", dry.stdout).group(1))

    work = work_folder()
    # A changed training configuration (or relabelled data) trains in another folder, afresh.
    assert work_folder("--config", f"out={smoke}", "train={epochs: 2, batch_size: 4}") != work
    # Plant the checkpoint an interrupted job would have left, marked so that a resumed run is
    # told from a fresh one (which, with the same seed, would train the same weights).
    payload = torch.load(first, map_location="cpu", weights_only=True)
    payload["metrics"]["history"][0]["train_loss"] = 123.0
    work.mkdir(parents=True)
    torch.save(payload, work / "model.pt")
    result = snakemake(smoke, str(first), "--forcerun", "train")
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    after = torch.load(first, map_location="cpu", weights_only=True)
    assert after["metrics"]["history"][0]["train_loss"] == 123.0  # resumed, not trained again
    assert after["epoch"] == 1
    assert json.loads((first.parent / "model.metrics.json").read_text())["history"][0]["train_loss"] == 123.0
    assert (first.parent / "model.curves.png").exists()
    assert not work.exists()
    ran = re.findall(r"^(?:local)?rule (\w+):", result.stdout + result.stderr, flags=re.M)
    assert ran == ["train"], ran


def test_jobs_run_through_a_cluster_executor(tmp_path):
    """The workflow's cluster path: with the local-cluster profile every job is submitted by the
    generic cluster executor through a scheduler's stand-in (submit.sh), as on SLURM through
    its plugin; the scenes checkpoint and the episodes job both go that way."""
    import gzip

    profile = ROOT / "pipelines" / "profiles" / "local-cluster"
    out, logs = tmp_path / "smoke", tmp_path / "logs"
    # No -c, as the profile's comment has it: a cluster executor knows no total of cores.
    result = snakemake(out, "--profile", str(profile), "--cluster-generic-submit-cmd", str(profile / "submit.sh"),
                       "--latency-wait", "5", str(out / "episodes" / "test.json.gz"),
                       env={"NAVKIT_CLUSTER_LOGS": str(logs)}, cores=None)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    submitted = (logs / "submitted.txt").read_text().splitlines()
    assert sorted(Path(line.split()[1]).name.split(".")[1] for line in submitted) == ["episodes", "scenes"]
    assert "external jobid" in result.stdout + result.stderr
    episodes = json.loads(gzip.decompress((out / "episodes" / "test.json.gz").read_bytes()))["episodes"]
    assert len(episodes) == 2  # one test scene, two episodes (pipelines/config/smoke.yaml)
