"""grasp demo end to end on a small config, grasp report, and the page in a real browser."""

import json
import re
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from grasp.cli import main

SMALL_DEMO = """
learner:
  episodes: 2
  episodes_per_round: 2
  value_iteration_depth: 0
  episode_time_s: 1.5
  validation_trials: 1
  checkpoint_every: 2
  initiation_set:
    - {palm_offset_m: [0.0, 0.0, 0.04]}
evaluation:
  episode_time_s: 2.5
  standard_shake_time_s: 0.2
demo:
  objects: [box]
  conditions: [static, moving]
  trials: 2
  moving_trials: 1
  seed: 1
  test_set: [can]
  test_set_trials: 1
  alone_episodes: 2
"""


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    config = root / "small.yaml"
    config.write_text(SMALL_DEMO)
    out = root / "run"
    assert main(["demo", "--out", str(out), "--config", str(config)]) == 0
    return out


def test_the_demo_writes_policy_results_recordings_and_page(demo_dir):
    for name in ("index.html", "policy.npz", "episodes.jsonl", "config.yaml", "summary.json",
                 "policy_alone.npz", "episodes_alone.jsonl", "config_alone.yaml",
                 "validation.jsonl", "validation_alone.jsonl", "validation_episodes.svg",
                 "validation_time.svg", "box.html", "box_moving.html", "learning_curve.svg",
                 "quality.svg"):
        assert (demo_dir / name).is_file(), name
    from grasp.qfunction import QFunction
    q = QFunction.load(demo_dir / "policy.npz")
    assert len(q) > 0 and q.metadata["training"]["episodes_done"] == 2
    alone = QFunction.load(demo_dir / "policy_alone.npz")
    assert alone.metadata["training"]["episodes_done"] == 2
    assert yaml_strategies(demo_dir / "config_alone.yaml") == []
    assert yaml_strategies(demo_dir / "config.yaml") != []
    summary = json.loads((demo_dir / "summary.json").read_text())
    seen = {(e["policy"], e["condition"]) for e in summary["evaluations"]}
    assert seen == {(p, c) for p in ("learned", "learned-alone", "rules", "scripted", "random")
                    for c in ("static", "moving")}
    for e in summary["evaluations"]:
        # Moving, the baselines run demo.moving_trials; the learned policy and the rules it
        # must beat (demo.moving_target_policies) every draw.
        few = e["condition"] == "moving" and e["policy"] not in ("learned", "rules")
        assert e["trials"] == (1 if few else 2)
        # The standard test at rest only, for the learned and the scripted policy (the
        # default demo.standard_test_policies); a dash in the report where it did not run.
        standard = e["condition"] == "static" and e["policy"] in ("learned", "scripted")
        assert e["standard_shake_trials"] == (e["trials"] if standard else 0)
        assert (e["standard_shake_success_rate"] is None) == (not standard)
        saved = json.loads((demo_dir / "eval" / f"{e['policy']}_box_{e['condition']}.json")
                           .read_text())
        assert len(saved["per_trial"]) == e["trials"]
        # The learner alone was trained deciding every 0.5 s, and is judged so.
        assert e["decision_period_s"] == (0.5 if e["policy"] == "learned-alone" else 0.1)
    assert "states, deciding every 0.1 s) and for 2 without them" in summary["headline"]
    assert "states, deciding every 0.5 s). Frozen" in summary["headline"]
    timing = summary["timing"]
    assert timing["steps_per_s"] > 0 and timing["quality_ms"] > 0
    assert timing["decisions_per_s"] > 0 and timing["decisions_per_s_total"] > 0
    assert timing["training_s"] > 0 and timing["training_alone_s"] > 0
    # The timings name the process environment they ran in (grasp.launch), on the page too.
    assert set(timing["environment"]) == {"GLIBC_TUNABLES", "OPENBLAS_NUM_THREADS"}
    assert len(summary["quality_trace"]["epsilon"]) == 25  # one per decision of 2.5 s
    page = (demo_dir / "index.html").read_text()
    assert "<table>" in page and "box.html" in page and "learning_curve.svg" in page
    assert "box_moving.html" in page
    assert "cores; process environment GLIBC_TUNABLES=" in page
    # The test set: the learned and the scripted policy on an object never trained on.
    assert {(r["policy"], r["object"], r["trials"]) for r in summary["test_set"]} == {
        ("learned", "can", 1), ("scripted", "can", 1)}
    assert (demo_dir / "eval" / "test_set" / "learned_can.json").is_file()
    # Its targets are the lift, the shake and the depth: no standard test (the default).
    assert all(r["standard_shake_trials"] == 0 for r in summary["test_set"])
    assert "The test set: objects never trained on" in page and "<td>can</td>" in page
    # Each object's failed trials are told why, from their records, on the page too.
    from grasp.evaluation import failure, failures_text
    learned_can = json.loads((demo_dir / "eval" / "test_set" / "learned_can.json").read_text())
    (row,) = [r for r in summary["test_set"] if r["policy"] == "learned"]
    reasons = [failure(r) for r in learned_can["per_trial"]]
    assert sum(row["failures"].values()) == sum(reason is not None for reason in reasons)
    assert "why the learned policy's failed trials failed" in page
    assert f"<td>{failures_text(row)}</td>" in page
    for html_file in ("index.html", "box.html", "box_moving.html"):
        html_file = demo_dir / html_file
        text = html_file.read_text()
        # Opens offline: no script, style or frame is fetched from anywhere.
        assert not re.search(r"""<(script|link|iframe|img)[^>]+(src|href)=["']?(https?:)?//""",
                             text), html_file


def yaml_strategies(path):
    import yaml
    return yaml.safe_load(path.read_text())["learner"]["strategies"]


def test_the_demo_pairs_policies_on_the_same_draws(demo_dir):
    summary = json.loads((demo_dir / "summary.json").read_text())
    pairs = {(c["first"], c["second"], c["key"]) for c in summary["comparisons"]}
    assert pairs == {(a, b, k) for a, b in (("learned", "rules"), ("learned-alone", "scripted"),
                                            ("learned", "scripted"))
                     for k in ("shake", "lift")}
    for c in summary["comparisons"]:
        first = json.loads((demo_dir / "eval" / f"{c['first']}_box_static.json").read_text())
        second = json.loads((demo_dir / "eval" / f"{c['second']}_box_static.json").read_text())
        (cell,) = [x for x in c["cells"] if x["condition"] == "static"]
        key = f"{c['key']}_success"
        won = sum(a[key] and not b[key] for a, b in zip(first["per_trial"], second["per_trial"]))
        lost = sum(b[key] and not a[key] for a, b in zip(first["per_trial"], second["per_trial"]))
        assert (cell["won"], cell["lost"], cell["trials"]) == (won, lost, 2)
        # The moving cell pairs only the draws both ran (the baselines run one; the rules,
        # whose comparison with the learned policy is a target, every draw).
        (moving,) = [x for x in c["cells"] if x["condition"] == "moving"]
        both_full = (c["first"], c["second"]) == ("learned", "rules")
        assert moving["trials"] == (2 if both_full else 1)
        assert c["pooled"]["trials"] == (4 if both_full else 3)
    lines = [json.loads(x) for x in (demo_dir / "validation.jsonl").read_text().splitlines()]
    # Validated before training and at the checkpoint, always on the same draws.
    assert [v["episodes"] for v in lines] == [0, 2]
    assert lines[0]["yaw_rad"] == lines[1]["yaw_rad"] and lines[0]["seed"] != 1
    page = (demo_dir / "index.html").read_text()
    assert "sign test" in page and "validation_episodes.svg" in page
    assert "learned-alone" in page


def test_the_report_sets_deep_rl_runs_beside_the_learner(demo_dir, tmp_path):
    from grasp.report import grasp_share_by_decisions

    assert grasp_share_by_decisions([10, 20, 30], [True, False, True], window=2) == (
        [10, 30, 60], [1.0, 0.5, 0.5])
    copy = tmp_path / "copy"
    shutil.copytree(demo_dir, copy)
    assert "Against deep RL" not in (copy / "index.html").read_text()  # optional
    dqn = copy / "sb3" / "dqn"
    (dqn / "eval").mkdir(parents=True)
    (dqn / "sb3.json").write_text(json.dumps({"algo": "dqn", "steps": 8248, "environments": 2,
                                              "training_wall_s": 784.2}))
    (dqn / "monitor.csv").write_text('#{"t_start": 0}\nr,l,t,end\n1.5,40,4.1,time limit\n'
                                     '90.0,12,5.0,grasp\n')
    (dqn / "eval" / "summary.json").write_text(json.dumps([
        {"object": "box", "lift_success_rate": 0.3, "shake_success_rate": 0.2}]))
    assert main(["report", str(copy)]) == 0
    page = (copy / "index.html").read_text()
    assert "Against deep RL" in page
    assert "<td>dqn (DQN, 2 environments)</td><td>8,248</td><td>784</td>" \
           "<td>30% / 20%</td>" in page
    svg = (copy / "deep_rl.svg").read_text()
    assert ">dqn</text>" in svg and ">learned-alone</text>" in svg


def test_the_report_sets_other_training_runs_and_snapshots_beside_the_learner(demo_dir,
                                                                              tmp_path):
    from grasp.report import first_reaching, validation_by_decisions

    # Checks after 0 and 2 episodes of 10 and 20 decisions: at 0 and at 30 decisions.
    episodes = [{"episode": k, "length": n, "grasped": g}
                for k, (n, g) in enumerate([(10, False), (20, True), (30, True)])]
    checks = [{"episodes": 0, "lift_success_rate": 0.5},
              {"episodes": 2, "lift_success_rate": 0.9}]
    assert validation_by_decisions(episodes, checks) == ([0, 30], [0.5, 0.9])
    assert first_reaching([0, 30], [0.5, 0.9]) == 30
    assert first_reaching([0, 30], [0.5, 0.7]) is None
    assert first_reaching([0, 30], [0.8, 0.7]) == 0  # reached before any episode
    copy = tmp_path / "copy"
    shutil.copytree(demo_dir, copy)
    long = copy / "train" / "long"
    (long / "eval").mkdir(parents=True)
    shutil.copy(demo_dir / "config_alone.yaml", long / "config.yaml")  # the learner alone
    (long / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    (long / "validation.jsonl").write_text("".join(json.dumps(c) + "\n" for c in checks))
    (long / "eval" / "summary.json").write_text(json.dumps([
        {"object": "box", "lift_success_rate": 0.75, "shake_success_rate": 0.55}]))
    dqn = copy / "sb3" / "dqn"
    (dqn / "snapshots" / "model_4000_steps").mkdir(parents=True)
    (dqn / "sb3.json").write_text(json.dumps({"algo": "dqn", "steps": 8248, "environments": 2,
                                              "training_wall_s": 784.2}))
    (dqn / "snapshots" / "model_4000_steps" / "summary.json").write_text(json.dumps([
        {"object": "box", "lift_success_rate": 0.85, "shake_success_rate": 0.4}]))
    assert main(["report", str(copy)]) == 0
    page = (copy / "index.html").read_text()
    assert "<td>long (grasp train, 3 episodes, no rules)</td><td>60</td><td>–</td>" \
           "<td>75% / 55%</td><td>30</td></tr>" in page
    # Never judged as a whole, but its snapshot after 4,000 steps lifted 85%.
    assert "<td>dqn (DQN, 2 environments)</td><td>8,248</td><td>784</td><td>–</td>" \
           "<td>4,000</td></tr>" in page
    svg = (copy / "lift_by_decisions.svg").read_text()
    assert ">long</text>" in svg and ">dqn</text>" in svg
    (long / "config.yaml").unlink()
    assert main(["report", str(copy)]) == 2


def test_the_report_names_a_malformed_deep_rl_file(demo_dir, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(demo_dir, copy)
    dqn = copy / "sb3" / "dqn"
    (dqn / "eval").mkdir(parents=True)
    (dqn / "sb3.json").write_text(json.dumps({"algo": "dqn", "steps": 8248}))
    before = (copy / "index.html").read_text()
    assert main(["report", str(copy)]) == 2
    err = capsys.readouterr().err
    assert "sb3.json: not the sb3.json grasp train-sb3 writes" in err
    assert "environments, training_wall_s" in err and "summary.json" not in err
    (dqn / "sb3.json").write_text(json.dumps({"algo": "dqn", "steps": 8248, "environments": 2,
                                              "training_wall_s": 784.2}))
    (dqn / "eval" / "summary.json").write_text(json.dumps({"box": 0.3}))
    assert main(["report", str(copy)]) == 2
    assert "eval/summary.json: not the summary.json grasp eval --objects writes" \
        in capsys.readouterr().err
    assert (copy / "index.html").read_text() == before  # nothing half-written


def test_report_rebuilds_the_page_from_the_run_directory(demo_dir, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(demo_dir, copy)
    (copy / "index.html").unlink()
    (copy / "learning_curve.svg").unlink()
    assert main(["report", str(copy)]) == 0
    assert (copy / "index.html").read_text() == (demo_dir / "index.html").read_text()
    assert (copy / "learning_curve.svg").read_text().startswith("<svg")
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "no such run directory" in capsys.readouterr().err
    (copy / "summary.json").write_text("{}")
    assert main(["report", str(copy)]) == 2
    assert "summary.json" in capsys.readouterr().err


def _png_pixels(path: Path) -> np.ndarray:
    """RGB(A) pixels of a PNG (8-bit, non-interlaced), decoded with zlib alone."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    assert depth == 8 and interlace == 0
    channels = {2: 3, 6: 4}[colour]
    raw = zlib.decompress(idat)
    stride = width * channels
    out = np.zeros((height, stride), dtype=np.int32)
    previous = np.zeros(stride, dtype=np.int32)
    for row in range(height):
        start = row * (stride + 1)
        kind, line = raw[start], np.frombuffer(raw[start + 1:start + 1 + stride],
                                                dtype=np.uint8).astype(np.int32)
        current = np.zeros(stride, dtype=np.int32)
        for i in range(stride):
            a = current[i - channels] if i >= channels else 0
            b = previous[i]
            c = previous[i - channels] if i >= channels else 0
            if kind == 0:
                predictor = 0
            elif kind == 1:
                predictor = a
            elif kind == 2:
                predictor = b
            elif kind == 3:
                predictor = (a + b) // 2
            else:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                predictor = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            current[i] = (line[i] + predictor) & 0xFF
        out[row], previous = current, current
    return out.reshape(height, width, channels)[:, :, :3]


BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")


def _headless(args, folder, attempts=3, timeout=90):
    """Runs headless Chromium on `args` with a fresh profile each time; returns its stdout.
    Headless Chromium now and then hangs, before rendering or after writing its screenshot
    without exiting, so a run that times out counts if its screenshot is written and is
    tried again if not; what the page shows is asserted by the caller."""
    shot = next((Path(a.split("=", 1)[1]) for a in args if a.startswith("--screenshot=")),
                None)
    for attempt in range(attempts):
        profile = folder / f"chromium-profile-{attempt}"
        try:
            return subprocess.run([BROWSER, "--headless", "--no-sandbox", "--disable-gpu",
                                   "--hide-scrollbars", f"--user-data-dir={profile}", *args],
                                  capture_output=True, text=True, timeout=timeout).stdout
        except subprocess.TimeoutExpired:
            if shot is not None and shot.exists() and shot.stat().st_size > 0:
                return ""
    pytest.fail(f"headless Chromium timed out {attempts} times on {args[-1]}")


@pytest.mark.skipif(BROWSER is None, reason="no Chromium installed (Debian: chromium)")
def test_the_page_loads_and_the_animation_draws_in_a_browser(demo_dir, tmp_path):
    flags = ["--allow-file-access-from-files", "--virtual-time-budget=8000"]
    dom = _headless(flags + ["--dump-dom", (demo_dir / "index.html").as_uri()], tmp_path)
    assert "lift success" in dom and "<iframe" in dom
    shot = tmp_path / "box.png"
    _headless(flags + ["--window-size=320,240", f"--screenshot={shot}",
                       (demo_dir / "box.html").as_uri()], tmp_path)
    pixels = _png_pixels(shot)
    # The canvas drew the scene: the table, the hand, the box and shading give hundreds of
    # colours, where a page that failed to start is one flat colour.
    colours = len(np.unique(pixels.reshape(-1, 3) // 8, axis=0))
    assert colours > 100, f"only {colours} colours: the animation did not draw"


@pytest.mark.skipif(BROWSER is None, reason="no Chromium installed (Debian: chromium)")
@pytest.mark.parametrize("plot", ["validation_episodes.svg", "validation_time.svg",
                                  "learning_curve.svg"])
def test_the_learning_plots_draw_both_runs_in_a_browser(demo_dir, tmp_path, plot):
    shot = tmp_path / "plot.png"
    _headless(["--window-size=640,300", f"--screenshot={shot}", (demo_dir / plot).as_uri()],
              tmp_path)
    pixels = _png_pixels(shot).reshape(-1, 3)

    def drawn(colour):
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        return int(np.sum(np.all(np.abs(pixels - rgb) < 40, axis=1)))

    # Each run's line (and its label) is there in its own colour: learned, learned alone.
    from grasp.report import RUN_COLOURS
    for name in ("learned", "learned-alone"):
        assert drawn(RUN_COLOURS[name][0]) > 30, f"{plot}: no {name} line"


def test_quick_shrinks_every_step_the_test_set_too():
    from grasp.config import load_config
    from grasp.demo import QUICK, make_quick

    config = make_quick(load_config())
    assert config.learner.episodes == QUICK["episodes"]
    assert config.demo.trials == 1 and config.demo.conditions == ["static"]
    assert len(config.demo.test_set) == 3 and config.demo.test_set_trials == 1


def test_the_notes_name_each_target_missed_and_only_those():
    from grasp.demo import notes

    def evaluation(policy, obj, lift, shake):
        return {"policy": policy, "object": obj, "condition": "static",
                "lift_success_rate": lift, "shake_success_rate": shake,
                "lift_ci95": [lift - 0.1, lift], "shake_ci95": [shake - 0.1, shake]}
    said = notes([evaluation("scripted", "mug", 1.0, 0.85),   # shake target 90%: missed
                  evaluation("scripted", "box", 1.0, 0.90),   # met, at the target itself
                  evaluation("learned", "box", 0.95, 0.90)], [])
    missed = [line for line in said if line.startswith("Target missed")]
    assert missed == ["Target missed: shake success of the scripted policy on the mug (static) "
                      "is 85%, the target 90%."]


def test_the_notes_count_the_draws_where_the_rules_decided_as_the_learned_policy():
    from grasp.demo import notes

    def evaluation(policy, obj, trials, replayed_from):
        return {"policy": policy, "object": obj, "condition": "static", "trials": trials,
                "lift_success_rate": 1.0, "shake_success_rate": 1.0, "lift_ci95": [0.9, 1.0],
                "shake_ci95": [0.9, 1.0], "replayed_from": replayed_from}
    said = notes([evaluation("learned", "box", 20, {}),
                  evaluation("rules", "box", 20, {"learned": 12}),
                  evaluation("rules", "mug", 5, {})], [])
    (line,) = [n for n in said if n.startswith("The rules alone decided")]
    assert "on 12 of 25 draws (box static 12 of 20, mug static 0 of 5)" in line


def test_the_learner_alone_decides_at_its_own_period_for_its_own_episodes():
    from grasp.config import load_config
    from grasp.demo import alone_config

    config = load_config()
    config.learner.episodes, config.learner.checkpoint_every = 300, 60
    config.demo.alone_decision_period_s, config.demo.alone_episodes = 0.5, 1000
    config.demo.alone_approach_speed_m_per_s = 0.24
    alone = alone_config(config)
    assert alone.decision_period_s == 0.5 and alone.learner.episodes == 1000
    assert alone.controller.approach_speed_m_per_s == 0.24
    assert alone.learner.strategies == [] and alone.learner.reach == float("inf")
    # As many validation checkpoints as the run with rules: 300 / 60 = 5, so every 200.
    assert alone.learner.checkpoint_every == 200
    assert config.decision_period_s == 0.1 and config.learner.episodes == 300  # untouched
    assert config.controller.approach_speed_m_per_s == 0.12
    config.demo.alone_decision_period_s, config.demo.alone_episodes = 0.0, 0  # the paper's form
    config.demo.alone_approach_speed_m_per_s = 0.0
    paper = alone_config(config)
    assert (paper.decision_period_s, paper.learner.episodes, paper.learner.checkpoint_every,
            paper.controller.approach_speed_m_per_s) == (0.1, 300, 60, 0.12)


def test_the_page_names_the_process_environment_its_timings_ran_in():
    from grasp.report import _machine_text

    timing = {"machine": "x86_64, 2 cores",
              "environment": {"GLIBC_TUNABLES": "", "OPENBLAS_NUM_THREADS": None}}
    assert _machine_text(timing) == ("x86_64, 2 cores; process environment GLIBC_TUNABLES='', "
                                     "OPENBLAS_NUM_THREADS=unset")
    timing["environment"] = {"GLIBC_TUNABLES": "glibc.malloc.tcache_count=200",
                             "OPENBLAS_NUM_THREADS": "1"}
    assert _machine_text(timing).endswith(
        "GLIBC_TUNABLES=glibc.malloc.tcache_count=200, OPENBLAS_NUM_THREADS=1")
    # A run from before the environment was recorded: the machine alone.
    assert _machine_text({"machine": "x86_64, 2 cores"}) == "x86_64, 2 cores"
