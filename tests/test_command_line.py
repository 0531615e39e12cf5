"""The command line a user can trust, through the installed entry point (a subprocess): every
mistake is one line naming the flag, path or field, exit 2, before any work and with no file
written or replaced; runs are never overwritten unasked; every flag has help and a default."""

import argparse
import json
import subprocess
import sys

import pytest

from grasp.cli import make_parser
from grasp.config import load_config

TINY_RUN = """learner:
  value_iteration_depth: 0
  episodes: 2
  episodes_per_round: 2
  episode_time_s: 0.5
  checkpoint_every: 2
  validation_trials: 0
  workers: 1
"""


def grasp(*args, cwd):
    return subprocess.run([sys.executable, "-m", "grasp.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def one_error_line(result, *words):
    """The run failed with exit 2 and one line on stderr holding every word."""
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert "Traceback" not in result.stderr
    return lines[0]


def snapshot(folder):
    """Every file under `folder` with its bytes: what a refused command must leave as it was."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A finished two-episode run, made once through `grasp train`."""
    folder = tmp_path_factory.mktemp("cli")
    (folder / "tiny.yaml").write_text(TINY_RUN)
    result = grasp("train", "--config", "tiny.yaml", "--out", "run", cwd=folder)
    assert result.returncode == 0, result.stderr
    return folder


@pytest.mark.parametrize("config_text, flags, words", [
    ("scene: {object: bananna}\n", [], ["scene.object: unknown object 'bananna'",
                                        "expected one of box, mug, banana"]),
    ("", ["--episodes", "-3"], ["argument --episodes: must be at least 0, got -3"]),
    ("", ["--workers", "-1"], ["argument --workers: must be at least 0, got -1"]),
    ("learner: {episode: 3}\n", [], ["unknown field learner.episode",
                                     "did you mean learner.episodes?", "learner has"]),
    ("parallel: {backend: rays}\n", [], ["parallel.backend must be one of processes, ray"]),
    ("", ["--address", "127.0.0.1:1"], ["--address 127.0.0.1:1 joins a Ray cluster",
                                        "goes with --backend ray"]),
    ("", ["--backend", "ray", "--address", "head"], ["parallel.address must be auto, HOST:PORT"]),
    # Nothing listens there: said in seconds, where Ray itself would retry for minutes.
    ("", ["--backend", "ray", "--address", "127.0.0.1:1"],
     ["parallel.address 127.0.0.1:1: no Ray head answers there (connection refused)"]),
])
def test_training_mistakes_stop_before_any_file_or_worker(tmp_path, config_text, flags, words):
    (tmp_path / "c.yaml").write_text(config_text)
    result = grasp("train", "--config", "c.yaml", "--out", "D", *flags, cwd=tmp_path)
    one_error_line(result, *words)
    assert "worker process died" not in result.stderr
    assert not (tmp_path / "D").exists()


@pytest.mark.parametrize("flags, words", [
    (["--seed", "-1"], ["argument --seed: must be at least 0, got -1"]),
    (["--seed", str(2**32)], ["argument --seed: must be at most 4294967295"]),
    (["--trials", "0"], ["argument --trials: must be at least 1"]),
    (["--json", "a_folder"], ["--json a_folder: is a folder"]),
    (["--json", "a_file/out.json"], ["--json a_file/out.json: a_file is a file, not a folder"]),
    (["--json", "/proc/grasp/out.json"], ["--json /proc/grasp/out.json: cannot write in /proc"]),
    (["--condition", "windy"], ["argument --condition: invalid choice: 'windy'", "static"]),
    (["--policy", "scripte"], ["scripte: no such policy file",
                               "expected scripted, random, rules or a policy file"]),
    (["--policy", "tiny.yaml"], ["tiny.yaml: not a readable policy file: not an .npz archive"]),
])
def test_eval_mistakes_are_one_line_before_any_trial(tmp_path, flags, words):
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "a_file").write_text("kept\n")
    (tmp_path / "tiny.yaml").write_text(TINY_RUN)
    before = snapshot(tmp_path)
    if "--policy" not in flags:
        flags = ["--policy", "scripted", *flags]
    result = grasp("eval", *flags, cwd=tmp_path)
    line = one_error_line(result, *words)
    assert "pickle" not in line
    assert "trial" not in result.stdout  # refused before the first trial ran
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("args, words", [
    (["simulate", "--object-yaw-deg", "nan"], ["argument --object-yaw-deg: must be a finite"]),
    (["simulate", "--config", "nan.yaml"], ["scene.object_yaw_rad is not a number (NaN)"]),
    (["simulate", "--config", "inf.yaml"], ["scene.object_yaw_rad must be finite, got inf"]),
    (["simulate", "--config", "a_folder"], ["a_folder: is a folder; expected a YAML config"]),
    (["simulate", "--object", "a_folder"], ["--object: a_folder: is a folder; expected an SDF"]),
    (["eval", "--policy", "a_folder"], ["a_folder: is a folder; expected a policy file"]),
    (["bench", "--objects", "box,,mug"], ["--objects: an empty object name"]),
    (["report", "a_folder"], ["a_folder/summary.json: missing", "nor a grasp train run"]),
])
def test_values_of_the_wrong_kind_are_named(tmp_path, args, words):
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "nan.yaml").write_text("scene: {object_yaw_rad: .nan}\n")
    (tmp_path / "inf.yaml").write_text("scene: {object_yaw_rad: .inf}\n")
    before = snapshot(tmp_path)
    one_error_line(grasp(*args, cwd=tmp_path), *words)
    assert snapshot(tmp_path) == before


def test_simulate_and_demo_refuse_outputs_that_cannot_be_written(tmp_path):
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "a_file").write_text("kept\n")
    one_error_line(grasp("simulate", "--html", "a_folder", cwd=tmp_path),
                   "--html a_folder: is a folder")
    one_error_line(grasp("demo", "--out", "a_file", cwd=tmp_path),
                   "--out a_file: is a file; expected a folder")
    one_error_line(grasp("train", "--out", "a_file/run", cwd=tmp_path),
                   "--out a_file/run: a_file is a file")
    one_error_line(grasp("bench", "--json", "a_folder", cwd=tmp_path),
                   "--json a_folder: is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "a_folder"]
    assert not list((tmp_path / "a_folder").iterdir())


def test_a_demo_folder_is_not_replaced_unasked(tmp_path):
    run = tmp_path / "demo"
    run.mkdir()
    (run / "summary.json").write_text("{}\n")
    before = snapshot(tmp_path)
    one_error_line(grasp("demo", "--out", "demo", cwd=tmp_path),
                   "--out demo already holds a demo run (summary.json)", "--force")
    assert snapshot(tmp_path) == before


def test_eval_uses_the_configs_object_names_the_condition_and_numbers_trials_once(tmp_path):
    (tmp_path / "mug.yaml").write_text("scene: {object: mug}\n")
    result = grasp("eval", "--policy", "scripted", "--config", "mug.yaml", "--trials", "1",
                   "--workers", "1", "--json", "out.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("  mug static scripted: trial 0 (1 of 1)")
    assert lines[1].startswith("mug static, scripted: lift") and "over 1 trial, seed 1" in lines[1]
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["object"] == "mug" and record["condition"] == "static"
    assert [t["trial"] for t in record["per_trial"]] == [0]
    assert lines[-1] == "wrote out.json"


def test_a_recording_to_a_file_does_not_announce_a_server(tmp_path):
    result = grasp("simulate", "--actions", "hold:0.01", "--html", "s.html", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "listening" not in result.stdout + result.stderr
    assert "wrote s.html" in result.stdout


def test_a_run_is_not_overwritten_unasked(trained_run):
    folder = trained_run
    before = snapshot(folder / "run")
    one_error_line(grasp("train", "--config", "tiny.yaml", "--out", "run", cwd=folder),
                   "--out run already holds a training run", "--resume run", "--force")
    one_error_line(grasp("train", "--resume", "run", "--config", "tiny.yaml", cwd=folder),
                   "--resume run goes on with the run's own config", "--config")
    one_error_line(grasp("train", "--resume", "run", "--out", "elsewhere", cwd=folder),
                   "--out cannot move it")
    one_error_line(grasp("train", "--resume", "run", "--episodes", "1", cwd=folder),
                   "--episodes 1: the run in run has done 2 episodes already")
    one_error_line(grasp("train", "--resume", "nothing", cwd=folder),
                   "--resume nothing: not a training run")
    finished = grasp("train", "--resume", "run", cwd=folder)
    assert finished.returncode == 0 and "run is finished: 2 of 2 episodes" in finished.stdout
    assert snapshot(folder / "run") == before
    assert not (folder / "elsewhere").exists()


def test_resume_records_its_episodes_and_force_starts_over(trained_run, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained_run / "run", run)
    (tmp_path / "tiny.yaml").write_text(TINY_RUN)
    longer = grasp("train", "--resume", "run", "--episodes", "4", cwd=tmp_path)
    assert longer.returncode == 0, longer.stderr
    assert "episodes 2 to 4" in longer.stdout
    assert load_config(run / "config.yaml").learner.episodes == 4
    assert len((run / "episodes.jsonl").read_text().splitlines()) == 4
    again = grasp("train", "--resume", "run", cwd=tmp_path)
    assert again.returncode == 0 and "4 of 4 episodes" in again.stdout
    forced = grasp("train", "--config", "tiny.yaml", "--out", "run", "--force", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert len((run / "episodes.jsonl").read_text().splitlines()) == 2
    assert load_config(run / "config.yaml").learner.episodes == 2
    # Killed before its first checkpoint: the suggested resume starts the run over.
    (run / "policy.npz").unlink()
    restarted = grasp("train", "--resume", "run", cwd=tmp_path)
    assert restarted.returncode == 0, restarted.stderr
    assert "no checkpoint yet" in restarted.stdout and (run / "policy.npz").exists()


def test_report_of_a_training_run(trained_run):
    result = grasp("report", "run", cwd=trained_run)
    assert result.returncode == 0, result.stderr
    page = (trained_run / "run" / "index.html").read_text()
    assert "Training on the box" in page and "ended in a grasp" in page
    for image in ("learning_curve.svg", "returns.svg"):
        assert f'src="{image}"' in page
        assert (trained_run / "run" / image).read_text().startswith("<svg")


def subcommand_actions():
    parser = make_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, command in sub.choices.items():
        for action in command._actions:
            if not isinstance(action, argparse._HelpAction):
                yield name, action


def test_every_flag_has_help_and_shows_its_default():
    for command, action in subcommand_actions():
        flag = f"grasp {command} {'/'.join(action.option_strings) or action.dest}"
        assert action.help and len(action.help) > 10, flag
        takes_value = action.nargs != 0 and action.option_strings and not action.required
        if takes_value:
            assert "default" in action.help, flag
    help_text = grasp("eval", "--help", cwd=".").stdout
    assert "(default: 1, the demo's test draws)" in " ".join(help_text.split())


def test_the_eval_seed_defaults_to_the_demos():
    args = make_parser().parse_args(["eval", "--policy", "scripted"])
    assert args.seed == load_config().demo.seed


def test_bench_json_says_where_it_wrote_and_does_not_print_the_json(tmp_path, monkeypatch,
                                                                    capsys):
    from grasp import bench
    from grasp.cli import main

    # The learner's and memory's parts take minutes; this checks what the command prints.
    monkeypatch.setattr(bench, "bench_learner", lambda out: {})
    monkeypatch.setattr(bench, "bench_memory", lambda out=print: {})
    replayed = bench.bench_replayed_trials
    monkeypatch.setattr(bench, "bench_replayed_trials",
                        lambda config, name, out=print: replayed(config, name, 1, out))
    launch = bench.bench_launch_environment
    monkeypatch.setattr(bench, "bench_launch_environment",
                        lambda config_path, name, out=print: launch(config_path, name, 1, out))
    path = tmp_path / "bench.json"
    assert main(["bench", "--objects", "box", "--runs", "1", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == f"wrote {path}"
    assert "{" not in out
    report = json.loads(path.read_text())
    box = report["objects"]["box"]
    assert box["sim_steps_per_s"]["median"] > 0
    # One run: the overhead is that run's full time over its replay's.
    assert box["overhead_ratio_runs"] == [box["overhead_ratio"]]
    assert box["overhead_ratio"] == pytest.approx(box["plant_only_steps_per_s"]["median"]
                                                  / box["sim_steps_per_s"]["median"])
    # Each contact model timed in the same run, against point contact.
    models = report["contact_models"]
    assert models["point"]["slowdown"] == 1.0
    assert models["pads"]["median"] > 0 and models["hydroelastic"]["median"] > 0
    assert "contact models on the box: point" in out
    # The rules run twice on a draw: the second replays the first, record for record.
    assert report["replayed_trials"] == report["replayed_trials_of"] == 1
    assert report["replayed_records_identical"] is True
    # The process environment against neither of its settings, each in fresh processes: the
    # grasp ends alike, bit for bit.
    assert report["launch_environment"]["OPENBLAS_NUM_THREADS"] == "1"
    assert report["launch_steps_per_s"] > 0 and report["plain_launch_steps_per_s"] > 0
    assert report["launch_speedup"] == pytest.approx(report["launch_steps_per_s"]
                                                     / report["plain_launch_steps_per_s"])
    assert report["launch_same_result"] is True
    assert "process environment (box, 1 fresh processes each" in out
    assert set(report["machine"]["environment"]) == {"GLIBC_TUNABLES", "OPENBLAS_NUM_THREADS"}
