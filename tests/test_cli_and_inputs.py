"""The command line: recordings, custom SDF objects, and clear one-line errors on bad input."""

import subprocess
import sys

import numpy as np
import pytest

from grasp.cli import main
from grasp.config import ConfigError, config_to_yaml, load_config
from grasp.objects import ObjectModelError, resolve_object

LINK = """<link name="{name}"><pose>{pose}</pose>
  <inertial><mass>0.1</mass><inertia><ixx>1e-4</ixx><iyy>1e-4</iyy><izz>1e-4</izz>
  <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
  <collision name="c"><geometry><sphere><radius>0.03</radius></sphere></geometry></collision>
  <visual name="v"><geometry><sphere><radius>0.03</radius></sphere></geometry></visual>
</link>"""


def sdf(body):
    return f'<?xml version="1.0"?><sdf version="1.9"><model name="thing">{body}</model></sdf>'


@pytest.fixture
def ball_sdf(tmp_path):
    path = tmp_path / "ball.sdf"
    path.write_text(sdf(LINK.format(name="ball", pose="0 0 0.03 0 0 0")))
    return path


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_simulate_writes_a_self_contained_recording(tmp_path, capsys):
    html = tmp_path / "sim" / "box.html"
    code, out, err = run_cli(["simulate", "--object", "box", "--actions",
                              "approach:0.3,close:0.2", "--html", str(html)], capsys)
    assert code == 0, err
    assert "touching it" in out and "object" in out
    text = html.read_text()
    assert "<script" in text and "meshcat" in text.lower()
    # No script is loaded from anywhere: everything is inlined.
    for marker in ('src="http', "src='http", 'src="//', "src='//"):
        assert marker not in text
    assert not list(html.parent.glob(".*.tmp"))


def test_eval_records_the_trial_it_evaluated(tmp_path, capsys):
    import json

    html, results = tmp_path / "watch" / "box.html", tmp_path / "box.json"
    code, out, err = run_cli(["eval", "--policy", "scripted", "--object", "box", "--trials", "2",
                              "--record", "1", "--html", str(html), "--json", str(results),
                              "--workers", "1"], capsys)
    assert code == 0, err
    assert "warning" not in err
    text = html.read_text()
    assert "<script" in text and "meshcat" in text.lower()
    for marker in ('src="http', "src='http", 'src="//', "src='//"):
        assert marker not in text
    assert not list(html.parent.glob(".*.tmp"))
    # The line names the recorded trial and ends as that trial of the evaluation ended.
    trial = json.loads(results.read_text())["per_trial"][1]
    (line,) = [x for x in out.splitlines() if x.startswith(f"wrote {html}")]
    assert "trial 1, " in line
    said = ("held through the pushes" if trial["shake_success"] else
            "lifted, not held" if trial["lift_success"] else "not lifted")
    assert said in line


@pytest.mark.parametrize("args, message", [
    (["--trials", "2", "--record", "2"], "--record 2: the evaluation has 2 trials, numbered 0 "
                                         "to 1"),
    (["--record", "0"], "--record K chooses the trial --html FILE records; give --html too"),
    (["--objects", "test_set", "--out", "OUT"], "--html records one object's trial; it goes "
                                                "with --object, not --objects"),
    (["--json", "HTML"], "--json and --html name the same file"),
])
def test_eval_refuses_a_recording_it_cannot_make(tmp_path, capsys, args, message):
    html = tmp_path / "trial.html"
    args = [str(tmp_path / "out") if a == "OUT" else str(html) if a == "HTML" else a
            for a in args]
    with_html = [] if "--record K" in message else ["--html", str(html)]
    code, out, err = run_cli(["eval", "--policy", "scripted"] + args + with_html, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not html.exists() and not (tmp_path / "out").exists()
    assert "trial 0" not in out  # refused before any trial ran


def test_an_sdf_path_with_one_free_body_loads_as_the_object(ball_sdf, capsys):
    code, out, err = run_cli(["simulate", "--object", str(ball_sdf), "--actions",
                              "approach:0.2"], capsys)
    assert code == 0, err
    assert "object ball" in out


@pytest.mark.parametrize("content, message", [
    (None, "no such SDF file"),
    ("<sdf version='1.9'><model name='x'><link name='a'>", "cannot parse"),
    (sdf(LINK.format(name="a", pose="0 0 0 0 0 0")
         + "<joint name='w' type='fixed'><parent>world</parent><child>a</child></joint>"),
     "expected exactly one free body, found 0"),
    (sdf(LINK.format(name="a", pose="0 0 0 0 0 0") + LINK.format(name="b", pose="0.1 0 0 0 0 0")),
     "expected exactly one free body, found 2"),
])
def test_bad_object_files_stop_with_one_line_naming_the_file(tmp_path, capsys, content,
                                                              message):
    path = tmp_path / "thing.sdf"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ObjectModelError, match=message):
        resolve_object(str(path))
    html = tmp_path / "out.html"
    code, out, err = run_cli(["simulate", "--object", str(path), "--html", str(html)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and message in lines[0]
    assert not html.exists()


@pytest.mark.parametrize("args, message", [
    (["simulate", "--object", "teapot"], "unknown object 'teapot'"),
    (["simulate", "--actions", "wiggle:0.1"], "unknown action 'wiggle'"),
    (["simulate", "--actions", "close:abc"], "is not a number"),
    (["simulate", "--actions", "close:-1"], "seconds must be positive"),
    (["simulate", "--actions", "close"], "is not name:seconds"),
    (["bench", "--objects", "teapot"], "unknown object 'teapot'"),
])
def test_bad_names_on_the_command_line(capsys, tmp_path, args, message):
    code, out, err = run_cli(args + (["--html", str(tmp_path / "x.html")]
                                     if args[0] == "simulate" else []), capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("yaml_text, message", [
    ("plant: {time_step: -0.001}\n", "plant.time_step must be a positive number"),
    ("plant: {time_step: 0}\n", "plant.time_step must be a positive number"),
    ("controller: {palm_speed_m_per_s: fast}\n", "controller.palm_speed_m_per_s: could not"),
    ("controller: {unknown_gain: 1}\n", "unknown_gain"),
    ("controller: {finger: {kp: 3.0, effort_limit: -0.5}}\n",
     "controller.finger.effort_limit must be a finite number >= 0"),
    ("scene: [1, 2\n", "config.yaml"),
    ("scene: {start_posture: fist}\n", "scene.start_posture 'fist'"),
    ("controller: {postures: {close: {thumb_wiggle: 1.0}}}\n", "unknown finger joint"),
    ("controller: {postures: {open: {palm_x: 1.0}}}\n", "controller.postures.open: unknown"),
    ("decision_period_s: 0.001\n", "decision_period_s must be at least"),
    ("reward: {wq: -1}\n", "reward.wq must be a number >= 0"),
    ("learner: {exploration: 1.5}\n", "learner.exploration must be in [0, 1]"),
    ("learner: {exploration: -0.1}\n", "learner.exploration must be in [0, 1]"),
    ("learner: {initiation_set: []}\n", "learner.initiation_set is empty"),
    ("learner: {episodes: many}\n", "learner.episodes"),
    ("learner: {strategies: [{where: 'p_PO_z < 0.1', prefer: wiggle, by: 1}]}\n",
     "unknown action 'wiggle'"),
    ("learner: {strategies: [{where: 'height < 0.1', prefer: close, by: 1}]}\n",
     "unknown state variable 'height'"),
    ("evaluation: {friction: [0.5, 2.5]}\n", "evaluation.friction must be [low, high]"),
    ("evaluation: {mass_scale: [1.5]}\n", "evaluation.mass_scale must be [low, high]"),
    ("evaluation: {episode_time_s: 0}\n", "evaluation.episode_time_s must be a positive"),
    ("demo: {conditions: [windy]}\n", "demo.conditions: unknown condition 'windy'"),
    ("demo: {trials: 0}\n", "demo.trials must be at least 1"),
    ("demo: {standard_test_policies: [learned, greedy]}\n",
     "demo.standard_test_policies: unknown policy 'greedy'"),
    ("demo: {moving_target_policies: [rule]}\n",
     "demo.moving_target_policies: unknown policy 'rule'"),
    ("learner: {scale_gap_m: -0.01}\n",
     "learner.scale_gap_m must be 0 (not compared) or positive"),
    ("learner: {scale_extent_m: .inf}\n",
     "learner.scale_extent_m must be 0 (not compared) or positive"),
    ("demo: {alone_decision_period_s: 0.01}\n",
     "demo.alone_decision_period_s must be at least controller.control_period_s (0.02)"),
    ("demo: {alone_episodes: -5}\n", "demo.alone_episodes must be at least 0"),
    ("demo: {alone_approach_speed_m_per_s: -0.2}\n",
     "demo.alone_approach_speed_m_per_s must be a number >= 0"),
    ("controller: {narrow_reach_m: -0.01}\n", "controller.narrow_reach_m must be a number >= 0"),
    ("scene: {elongated_ratio: 0.5}\n", "scene.elongated_ratio must be 0 (never) or a number >= 1"),
    ("scene: {elongated_ratio: .inf}\n", "scene.elongated_ratio must be 0 (never) or a number >= 1"),
    ("controller: {pinch_point_m: [0.03]}\n", "controller.pinch_point_m must be two finite numbers"),
    ("controller: {turn_clearance_m: -0.01}\n", "controller.turn_clearance_m must be a number >= 0"),
    ("controller: {low_pinch_depth_m: -0.01}\n", "controller.low_pinch_depth_m must be a number >= 0"),
    ("controller: {wide_close_width_m: -0.01}\n",
     "controller.wide_close_width_m must be a number >= 0"),
    ("controller: {wide_press_m: -0.01}\n", "controller.wide_press_m must be a number >= 0"),
    ("controller: {tall_height_m: -0.12}\n", "controller.tall_height_m must be a number >= 0"),
    ("controller: {tall_finger_speed_rad_per_s: -1.5}\n",
     "controller.tall_finger_speed_rad_per_s must be a number >= 0"),
    ("controller: {rim_pinch_height_m: -0.058}\n",
     "controller.rim_pinch_height_m must be a number >= 0"),
    ("scene: {reach_depth_m: -0.05}\n", "scene.reach_depth_m must be a number >= 0"),
    ("controller: {firm_pinch_width_m: -0.045}\n",
     "controller.firm_pinch_width_m must be a number >= 0"),
    ("controller: {tall_grasp_centre_m: [0.05]}\n",
     "controller.tall_grasp_centre_m must be two finite numbers"),
    ("controller: {grasp_centre_m: [0.06, 0.0, 0.03]}\n",
     "controller.grasp_centre_m must be two finite numbers"),
    # The validation set is never the test's draws.
    ("learner: {validation_trials: 2, validation_seed: 4}\ndemo: {seed: 4}\n",
     "learner.validation_seed must differ from demo.seed"),
    ("learner: {grasp_test: squeeze}\n", "learner.grasp_test must be one of none, lift, shake"),
    ("learner: {kernel_read: means}\n", "learner.kernel_read must be one of values, advantages"),
    ("learner: {trace_decay: 1.5}\n", "learner.trace_decay must be in [0, 1]"),
    ("learner: {moving_share: 1.5}\n", "learner.moving_share must be in [0, 1]"),
    ("learner: {moving_share: 0.5, start_draws: false}\n",
     "learner.moving_share (0.5) needs learner.start_draws"),
    ("learner: {neighbours: 0}\n", "learner.neighbours"),
    ("learner: [1, 2\n", "config.yaml"),
    ("parallel: {retries: -1}\n", "parallel.retries must be at least 0"),
    ("parallel: {backend: ray, address: 'ray://'}\n", "parallel.address must be auto, HOST:PORT"),
])
def test_bad_config_values_name_the_field(tmp_path, capsys, yaml_text, message):
    path = tmp_path / "config.yaml"
    path.write_text(yaml_text)
    code, out, err = run_cli(["simulate", "--config", str(path), "--actions", "hold:0.01"],
                             capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err


def test_config_loads_over_the_defaults(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text("plant: {time_step: 0.002}\ncontroller: {control_period_s: 0.02}\n")
    config = load_config(path)
    assert config.plant.time_step == 0.002 and config.controller.control_period_s == 0.02
    assert config.plant.contact_model == "point"  # kept from the defaults
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "missing.yaml")
    # An empty file, or one of comments only, changes nothing.
    (tmp_path / "empty.yaml").write_text("# nothing yet\n")
    assert config_to_yaml(load_config(tmp_path / "empty.yaml")) == config_to_yaml(load_config())


def test_a_finger_action_without_its_posture_is_named():
    from grasp.config import validate
    config = load_config()
    del config.controller.postures["pinch"]
    with pytest.raises(ConfigError, match="controller.postures has no posture 'pinch'"):
        validate(config)
    config = load_config()
    config.controller.wide_close_width_m = 0.075
    validate(config)
    del config.controller.postures["close_wide"]
    with pytest.raises(ConfigError, match="controller.wide_close_width_m is 0.075, but "
                                          "controller.postures has no posture 'close_wide'"):
        validate(config)
    config = load_config()
    del config.controller.postures["pinch_firm"]
    with pytest.raises(ConfigError, match="controller.firm_pinch_width_m is 0.045, but "
                                          "controller.postures has no posture 'pinch_firm'"):
        validate(config)
    config.controller.firm_pinch_width_m = 0.0  # never pinched firmly: but a ring's rim is
    with pytest.raises(ConfigError, match="controller.rim_pinch_height_m is 0.058, but "
                                          "controller.postures has no posture 'pinch_firm'"):
        validate(config)
    config.controller.rim_pinch_height_m = 0.0  # ... nor a ring's rim: none needed
    validate(config)


@pytest.mark.parametrize("seconds", [-1.0, float("inf")])
def test_a_standard_test_that_could_not_end_is_named(seconds):
    from grasp.config import validate
    config = load_config()
    config.evaluation.standard_shake_time_s = seconds
    with pytest.raises(ConfigError, match="evaluation.standard_shake_time_s must be a finite "
                                          "number >= 0"):
        validate(config)


def test_the_installed_command_exits_2_on_bad_input():
    result = subprocess.run([sys.executable, "-m", "grasp.cli", "simulate", "--actions",
                             "wiggle:0.1"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "unknown action 'wiggle'" in result.stderr


def _policy_variants(tmp_path):
    import json

    from grasp.actions import ACTION_NAMES
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES, STATE_SIZE
    good = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.1), 1.0)
    good.add(np.zeros(STATE_SIZE))
    good.save(tmp_path / "good.npz")
    data = (tmp_path / "good.npz").read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[:len(data) // 2])
    middle = len(data) // 2  # inside the stored arrays: the zip's checksum no longer holds
    (tmp_path / "corrupted.npz").write_bytes(data[:middle] + bytes(b ^ 0xFF for b in
                                                                  data[middle:middle + 64])
                                             + data[middle + 64:])
    QFunction(STATE_NAMES[:28], ACTION_NAMES, np.full(28, 0.1), 1.0).save(
        tmp_path / "28_states.npz")
    QFunction(STATE_NAMES, ACTION_NAMES[:14], np.full(STATE_SIZE, 0.1), 1.0).save(
        tmp_path / "14_actions.npz")
    with np.load(tmp_path / "good.npz") as arrays:
        arrays = dict(arrays)
    metadata = json.loads(str(arrays["metadata"]))
    metadata["format_version"] = 2
    arrays["metadata"] = np.array(json.dumps(metadata))
    np.savez(tmp_path / "version_2.npz", **arrays)


@pytest.mark.parametrize("name, message", [
    ("truncated.npz", "not a readable policy file"),
    ("corrupted.npz", "not a readable policy file"),
    ("version_2.npz", "policy format version 2, expected 1"),
    ("28_states.npz", "its state_names (28) differ from this build's (32): it lacks"),
    ("14_actions.npz", "its action_names (14) differ from this build's (15)"),
    ("missing.npz", "no such policy file"),
])
def test_bad_policy_files_stop_eval_with_one_line(tmp_path, capsys, name, message):
    _policy_variants(tmp_path)
    out = tmp_path / "result.json"
    code, _, err = run_cli(["eval", "--policy", str(tmp_path / name), "--trials", "1",
                            "--json", str(out)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert message in err and name in err
    assert not out.exists()


def test_merge_writes_one_policy_of_runs_trained_apart_and_refuses_what_cannot_be(tmp_path,
                                                                                  capsys):
    from grasp.actions import ACTION_NAMES
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES, STATE_SIZE

    def table(path, position, kernel_width=1.5, decision_period_s=None, approach=None,
              elongated_ratio=2.0):
        q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.1), 1.0, neighbours=16,
                      kernel_width=kernel_width)
        if decision_period_s is not None:
            config = load_config()
            config.decision_period_s = decision_period_s
            config.controller.approach_speed_m_per_s = approach or 0.12
            config.scene.elongated_ratio = elongated_ratio
            q.metadata["config_yaml"] = config_to_yaml(config)
        state = np.zeros(STATE_SIZE)
        state[0] = position
        q.update(q.add(state), 2, 5.0, 1.0)
        q.save(path)
        return path

    a, b = table(tmp_path / "a.npz", 0.0), table(tmp_path / "b.npz", 1.0)
    out = tmp_path / "merged.npz"
    code, text, err = run_cli(["merge", "--out", str(out), str(a), str(b)], capsys)
    assert code == 0 and err == "" and "2 states (1 + 1) from 2 policies" in text
    merged = QFunction.load(out)
    assert len(merged) == 2 and merged.visits[:, 2].tolist() == [1, 1]
    # An existing --out is kept unless --force; one policy, or ones that read differently,
    # are refused with one line, and nothing is written.
    code, _, err = run_cli(["merge", "--out", str(out), str(a), str(b)], capsys)
    assert code == 2 and "exists: pass --force" in err
    assert run_cli(["merge", "--force", "--out", str(out), str(a), str(b)], capsys)[0] == 0
    other = tmp_path / "other.npz"
    for args, message in (([str(a)], "at least two policy files"),
                          ([str(a), str(table(tmp_path / "c.npz", 2.0, 3.0))],
                           "its kernel_width (3.0) is not"),
                          ([str(table(tmp_path / "slow.npz", 0.0, decision_period_s=0.5)),
                            str(table(tmp_path / "fast.npz", 1.0, decision_period_s=0.1))],
                           "fast.npz: it decides every 0.1 s, "),
                          ([str(table(tmp_path / "slow.npz", 0.0, decision_period_s=0.5)),
                            str(table(tmp_path / "quick.npz", 1.0, decision_period_s=0.5,
                                      approach=0.24))],
                           "quick.npz: it approaches at 0.24 m/s, "),
                          ([str(table(tmp_path / "slow.npz", 0.0, decision_period_s=0.5)),
                            str(table(tmp_path / "framed.npz", 1.0, decision_period_s=0.5,
                                      elongated_ratio=0.0))],
                           "framed.npz: it reads an object's turn with scene.elongated_ratio 0, "),
                          ([str(a), str(tmp_path / "missing.npz")], "no such policy file"),
                          ([str(a), str(other)], "is one of the policies merged")):
        code, _, err = run_cli(["merge", "--out", str(other), *args], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and message in err
        assert not other.exists()
