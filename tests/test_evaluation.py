"""The grasp judge: lift and shake, and the Wilson interval of a success rate."""

import numpy as np
import pytest

from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.evaluation import PUSH_DIRECTIONS, JudgeSettings, judge_grasp, standard_shake
from grasp.significance import wilson_interval
from grasp.simulate import parse_action_sequence, run_sequence
from sequences import run_on_diagram


def judged(name, sequence, yaw=0.0):
    return judge_grasp(*run_on_diagram(sequence, object=name, object_yaw_rad=yaw))


# The box turned 0.7 rad: square to the hand (yaw 0) the little finger misses it, and the
# pushes turn it 16°, past the 15° allowed.
@pytest.mark.parametrize("name, yaw", [("box", 0.7), ("mug", 0.0)])
def test_a_scripted_grasp_survives_the_lift_and_the_pushes(name, yaw):
    result = judged(name, "approach:1.5,close:0.8", yaw)
    assert result.lift_success and result.shake_success
    assert result.clearance_after_lift_m > 0.05
    assert result.worst_shift_m < 0.02 and result.worst_turn_rad < 0.26


class WatchedSimulator:
    """A simulator that notes the full state at each Initialize: the standard test restores
    the lifted grasp and initializes once per direction."""

    def __init__(self, simulator):
        self.simulator, self.starts = simulator, []

    def get_mutable_context(self):
        return self.simulator.get_mutable_context()

    def AdvanceTo(self, t):
        return self.simulator.AdvanceTo(t)

    def Initialize(self, *params):
        context = self.simulator.get_context()
        self.starts.append((context.get_time(),
                            context.get_continuous_state_vector().CopyToVector(),
                            np.concatenate([context.get_discrete_state(k).value()
                                            for k in range(context.num_discrete_state_groups())])))
        return self.simulator.Initialize(*params)


def test_the_standard_tests_six_directions_each_start_from_the_lifted_grasp():
    from pydrake.systems.analysis import Simulator

    config = load_config()
    config.scene.object_yaw_rad = 0.7
    grasp = make_grasp_diagram(config)
    simulator = WatchedSimulator(Simulator(grasp.diagram))
    run_sequence(grasp, parse_action_sequence("approach:1.5,close:0.8"),
                 simulator=simulator.simulator)
    settings = JudgeSettings()
    result = judge_grasp(grasp, simulator, settings)
    assert result.lift_success
    # Restored after the lift and settle (2.3 s + 1.3 s), before the judge's 3 s of pushes.
    assert len(simulator.starts) == 6
    first_time, first_x, first_discrete = simulator.starts[0]
    assert first_time == pytest.approx(2.3 + settings.lift_time_s + settings.settle_time_s)
    for time, x, discrete in simulator.starts[1:]:
        assert time == first_time
        np.testing.assert_array_equal(x, first_x)
        np.testing.assert_array_equal(discrete, first_discrete)
    assert [d["direction"] for d in result.standard_shake] == [list(d) for d in PUSH_DIRECTIONS]
    # Each push moved the object a little (the grasp is not rigid) and the grip held it.
    assert all(0 < d["shift_m"] < 0.01 and d["turn_rad"] < 0.26 for d in result.standard_shake)
    assert result.standard_shake_success


def test_the_standard_test_cancels_gravity_as_worked_by_hand():
    """A free box far from the hand: with gravity cancelled, each 10 m/s² push moves it
    a t² / 2 (5 cm in 0.1 s; at a 1 ms step, a h² n(n + 1) / 2 = 5.05 cm) along its axis and
    turns it not at all. Gravity left on would drop it 4.9 cm more (7 cm along x, 9.9 cm
    along -z)."""
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    grasp = make_grasp_diagram(load_config())
    simulator = Simulator(grasp.diagram)
    context = simulator.get_mutable_context()
    plant_context = grasp.plant.GetMyMutableContextFromRoot(context)
    grasp.plant.SetFreeBodyPose(plant_context, grasp.object_body,
                                RigidTransform([0.4, 0.4, 0.6]))
    grasp.diagram.GetInputPort("action").FixValue(context, [0.0])
    grasp.diagram.GetInputPort("external_forces").FixValue(context, [])
    saved = context.Clone()
    for seconds, expected, held in ((0.1, 0.0505, False), (0.04, 0.0082, True)):
        pushes = standard_shake(grasp, simulator, saved, JudgeSettings(
            standard_push_time_s=seconds))
        for push in pushes:
            assert push["shift_m"] == pytest.approx(expected, rel=1e-3)
            assert push["turn_rad"] < 1e-6
            assert push["success"] is held  # within 5 cm, or not


class FailingSimulator(WatchedSimulator):
    """A simulator whose AdvanceTo raises as a diverged simulation does, from call `after` on
    (the judge calls it twice for the lift and the settle)."""

    def __init__(self, simulator, after):
        super().__init__(simulator)
        self.calls, self.after = 0, after

    def AdvanceTo(self, t):
        self.calls += 1
        if self.calls > self.after:
            raise RuntimeError("Quaternion is not normalized")
        return self.simulator.AdvanceTo(t)


def test_the_shake_stops_at_its_first_failure_and_a_failed_simulation_fails_it_alone():
    no_standard = JudgeSettings(standard_push_time_s=0.0)
    # Pushes of 300 m/s² turn the box past 15° in the scripted grasp (in the third push).
    grasp, simulator = run_on_diagram("approach:1.5,close:0.8", object_yaw_rad=0.7)
    watched = FailingSimulator(simulator, after=10_000)
    settings = JudgeSettings(standard_push_time_s=0.0, push_accel_m_per_s2=300.0)
    result = judge_grasp(grasp, watched, settings)
    assert result.lift_success and not result.shake_success and result.error is None
    assert result.worst_shift_m > settings.max_shift_m or \
        result.worst_turn_rad > settings.max_turn_rad
    pushed = watched.calls - 2  # one call per 20 ms sample, 25 a push
    assert 1 <= pushed < len(PUSH_DIRECTIONS) * 25
    assert simulator.get_context().get_time() == pytest.approx(
        2.3 + settings.lift_time_s + settings.settle_time_s + pushed * settings.sample_period_s)
    # A simulation that fails in the pushes fails the shake, not the lift made before it.
    grasp, simulator = run_on_diagram("approach:1.5,close:0.8", object_yaw_rad=0.7)
    result = judge_grasp(grasp, FailingSimulator(simulator, after=5), no_standard)
    assert result.lift_success and not result.shake_success
    assert result.error == "RuntimeError: Quaternion is not normalized"


def test_an_open_hand_lifts_nothing():
    result = judged("box", "approach:1.5,open:0.3")
    assert not result.lift_success and not result.shake_success
    assert result.standard_shake_success is False and result.standard_shake == []
    assert result.clearance_after_lift_m < 0.01


def test_eval_command_writes_its_schema(tmp_path, capsys):
    import json

    from grasp.cli import main
    out = tmp_path / "eval.json"
    grippy = tmp_path / "grippy.yaml"  # the box slips from the script at μ near 0.5
    grippy.write_text("evaluation: {friction: [0.85, 1.0]}\n")
    assert main(["eval", "--policy", "scripted", "--object", "box", "--trials", "2",
                 "--seed", "3", "--json", str(out), "--config", str(grippy)]) == 0
    result = json.loads(out.read_text())
    for key in ("object", "trials", "seed", "lift_success_rate", "shake_success_rate",
                "lift_ci95", "shake_ci95", "per_trial", "ranges", "standard_shake_trials",
                "standard_shake_success_rate", "standard_shake_ci95"):
        assert key in result
    assert result["trials"] == 2 and len(result["per_trial"]) == 2
    for record in result["per_trial"]:
        for key in ("lift_success", "shake_success", "epsilon_at_end", "time_to_grasp_s",
                    "segments_in_contact", "deepest_penetration_m", "standard_shake_success"):
            assert key in record
        assert len(record["standard_shake"]) == 6
        assert record["standard_shake_success"] == all(d["success"]
                                                       for d in record["standard_shake"])
    assert result["lift_success_rate"] == 1.0  # the script grasps the box
    assert result["standard_shake_trials"] == 2
    held = sum(r["standard_shake_success"] for r in result["per_trial"])
    assert result["standard_shake_success_rate"] == held / 2
    assert result["standard_shake_ci95"] == list(wilson_interval(held, 2))
    # One seed, one result.
    again = tmp_path / "again.json"
    main(["eval", "--policy", "scripted", "--trials", "2", "--seed", "3", "--json", str(again),
          "--config", str(grippy)])
    assert json.loads(again.read_text())["per_trial"] == result["per_trial"]


def test_eval_takes_a_policy_file_and_an_sdf_path(tmp_path, capsys):
    import json

    import numpy as np

    from grasp.actions import ACTION_NAMES
    from grasp.cli import main
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES, STATE_SIZE
    q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.1), 1e6)
    q.add(np.zeros(STATE_SIZE))
    q.assign(0, ACTION_NAMES.index("approach"), 1.0)
    q.save(tmp_path / "policy.npz")
    ball = tmp_path / "ball.sdf"
    ball.write_text(
        '<?xml version="1.0"?><sdf version="1.9"><model name="ball"><link name="ball">'
        '<pose>0 0 0.035 0 0 0</pose><inertial><mass>0.1</mass><inertia><ixx>5e-5</ixx>'
        '<iyy>5e-5</iyy><izz>5e-5</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>'
        '</inertial><collision name="c"><geometry><sphere><radius>0.035</radius></sphere>'
        '</geometry></collision></link></model></sdf>')
    out = tmp_path / "eval.json"
    assert main(["eval", "--policy", str(tmp_path / "policy.npz"), "--object", str(ball),
                 "--trials", "1", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["object"] == "ball"
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"not a policy")
    assert main(["eval", "--policy", str(bad), "--trials", "1"]) == 2
    assert "not a readable policy file" in capsys.readouterr().err


def test_a_trial_sets_the_drawn_friction_and_mass():
    from grasp.evaluation import TrialDraw, trial_start
    config = load_config()
    grasp = make_grasp_diagram(config)
    for mu in (0.5, 0.77, 1.0):
        draw = TrialDraw(palm_offset_m=(0.0, 0.0, 0.04), yaw_rad=0.3, mass_scale=1.4,
                         friction=mu)
        context = trial_start(grasp, draw, "static", config.evaluation)
        assert grasp.hand_object_friction(context) == pytest.approx(mu, abs=1e-12)
        # Worked by hand: skin 1.0 and object b combine to 2b/(1 + b) = mu.
        b = mu / (2 - mu)
        inspector = grasp.scene_graph.get_query_output_port().Eval(
            grasp.scene_graph.GetMyContextFromRoot(context)).inspector()
        object_mu = inspector.GetProximityProperties(grasp.object_geometries()[0]).GetProperty(
            "material", "coulomb_friction").dynamic_friction()
        assert object_mu == pytest.approx(b, abs=1e-12)
        assert grasp.object_body.get_mass(grasp.plant_context(context)) == pytest.approx(
            0.15 * 1.4)
    # The default context keeps the model's friction (0.8 on 1.0 skin: 2·0.8/1.8).
    assert grasp.hand_object_friction(grasp.diagram.CreateDefaultContext()) == pytest.approx(
        1.6 / 1.8)


def test_the_moving_condition_carries_the_object_toward_the_hand():
    import numpy as np
    from pydrake.systems.analysis import Simulator

    from grasp.episode import TableDrive
    from grasp.evaluation import TrialDraw, trial_start
    from grasp.state import object_motion
    config = load_config()
    grasp = make_grasp_diagram(config)
    simulator = Simulator(grasp.diagram)
    draw = TrialDraw(palm_offset_m=(0.0, 0.0, 0.10), yaw_rad=0.0, mass_scale=1.0, friction=0.9,
                     direction_rad=np.pi / 2, speed_m_per_s=0.2)  # starts at +y, moves to -y
    context = simulator.get_mutable_context()
    context.SetTimeStateAndParametersFrom(trial_start(grasp, draw, "moving",
                                                      config.evaluation))
    grasp.diagram.GetInputPort("action").FixValue(context, [0.0])  # hold, high above
    force_port = grasp.diagram.GetInputPort("external_forces")
    drive = TableDrive(grasp, context, draw, config.evaluation.moving_start_distance_m)
    simulator.Initialize()

    def com():
        return object_motion(grasp.diagram.GetOutputPort("object_state").Eval(context),
                             grasp.object_body.default_com())

    _, p0, _ = com()
    assert p0[1] == pytest.approx(0.08, abs=1e-3) and abs(p0[0]) < 1e-3
    while context.get_time() < 0.3 - 1e-9:
        force_port.FixValue(context, drive.forces(context))
        simulator.AdvanceTo(context.get_time() + 0.02)
    R, p, v = com()
    assert v[1] == pytest.approx(-0.2, abs=0.02) and abs(v[0]) < 0.01
    assert p[1] == pytest.approx(0.08 - 0.2 * 0.3, abs=0.01)
    assert R.matrix()[2, 2] > 0.999, "it slides upright, it does not tip"
    # Past twice the start distance the drive lets go, and friction stops it.
    while context.get_time() < 1.3 - 1e-9:
        force_port.FixValue(context, drive.forces(context))
        simulator.AdvanceTo(context.get_time() + 0.02)
    assert not drive.driving
    assert np.linalg.norm(com()[2][:2]) < 0.01


def test_parallel_trials_give_the_serial_records_and_the_moving_schema():
    """Two evaluations streamed to two workers as one (as the demo runs its evaluations)
    give each the records it gets alone and serially."""
    from grasp.evaluation import (Batch, JudgeSettings, RandomPolicy, ScriptedPolicy,
                                  evaluate, evaluate_batches)
    from grasp.objects import resolve_object
    config = load_config()
    config.evaluation.episode_time_s = 2.5
    batches = [Batch(resolve_object("box"), ScriptedPolicy(), 2, 5, "moving"),
               Batch(resolve_object("mug"), RandomPolicy(), 1, 6, "static",
                     JudgeSettings(standard_push_time_s=0.0))]
    alone = [evaluate(config, b.source, b.policy, b.trials, b.seed, b.condition, workers=1,
                      out=lambda line: None, judge=b.judge) for b in batches]
    streamed = list(evaluate_batches(config, batches, workers=2))
    assert [r["per_trial"] for r in streamed] == [r["per_trial"] for r in alone]
    assert [(r["object"], r["policy"], r["trials"]) for r in streamed] == \
        [("box", "scripted", 2), ("mug", "random", 1)]
    serial = alone[0]
    assert serial["condition"] == "moving"
    assert serial["ranges"]["moving_speed_m_per_s"] == [0.1, 0.3]
    for record in serial["per_trial"]:
        assert 0.1 <= record["speed_m_per_s"] <= 0.3 and 0.5 <= record["friction"] <= 1.0
        assert record["error"] is None


def test_eval_runs_the_rules_alone_and_names_the_choices_on_a_bad_policy(tmp_path, capsys):
    import json

    from grasp.cli import main
    from grasp.config import load_config
    from grasp.evaluation import make_policy

    rules = make_policy("rules")
    assert len(rules.q) == 0 and len(rules.q.rules) == len(load_config().learner.strategies)
    out = tmp_path / "rules.json"
    assert main(["eval", "--policy", "rules", "--object", "box", "--trials", "1", "--seed",
                 "1001", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["policy"] == "rules"
    # The rules turn, approach and close: the box is lifted, untrained (the first development
    # draw; the first of seed 3, at friction 0.56, slips out in the lift).
    assert result["per_trial"][0]["lift_success"]
    assert main(["eval", "--policy", "rulez", "--trials", "1", "--json",
                 str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "rulez" in err and "scripted, random, rules" in err
    assert not (tmp_path / "x.json").exists()


class _FailsOnTrial:
    """The scripted policy, except that on one trial's seed its look-up raises, as a frozen
    policy's may on a state it cannot read."""

    name = "flaky"

    def __init__(self, failing_seed):
        from grasp.evaluation import ScriptedPolicy

        self.failing_seed, self.inner, self.seed = failing_seed, ScriptedPolicy(), None

    def reset(self, seed):
        self.seed = seed

    def act(self, time_s, state, grasped=False):
        if self.seed == self.failing_seed and time_s > 0.5:
            raise ValueError("state of 29 values has a NaN")
        return self.inner.act(time_s, state, grasped)


def test_a_trial_that_raises_fails_alone_and_the_evaluation_goes_on():
    from grasp.evaluation import evaluate, trial_seed
    from grasp.objects import resolve_object

    config = load_config()
    config.evaluation.episode_time_s = 2.5
    config.evaluation.standard_shake_time_s = 0.0
    policy = _FailsOnTrial(trial_seed(3, 1))
    result = evaluate(config, resolve_object("box"), policy, 3, 3, workers=1, out=lambda _: None)
    errors = [r["error"] for r in result["per_trial"]]
    assert errors[0] is None and errors[2] is None
    assert errors[1] == "ValueError: state of 29 values has a NaN"
    assert result["failed_simulations"] == 1 and result["trials"] == 3
    assert result["per_trial"][0]["lift_success"] and not result["per_trial"][1]["lift_success"]
    # With the standard test off, the failed trial is not counted as failing it.
    assert result["per_trial"][1]["standard_shake_success"] is None
    assert result["standard_shake_success_rate"] is None
    # Why it failed is in the summary, beside the other trials' reasons (if any).
    assert result["failures"].get("failed with an error") == 1
    assert sum(result["failures"].values()) == sum(
        not r["shake_success"] for r in result["per_trial"])


def test_why_a_trial_failed_is_read_from_its_record_in_the_order_the_trial_runs():
    from grasp.evaluation import failure, failures, failures_text, summary_table

    held = dict(lift_success=True, shake_success=True, epsilon_at_end=0.05,
                segments_in_contact=5, worst_turn_rad=0.1, worst_shift_m=0.01, error=None)

    def record(**changes):
        return dict(held, **changes)

    dropped = dict(lift_success=False, shake_success=False)
    cases = [(record(), None),
             (record(**dropped, error="RuntimeError: x"), "failed with an error"),
             (record(**dropped, epsilon_at_end=0.0, segments_in_contact=0), "no finger on it"),
             (record(**dropped, epsilon_at_end=0.0), "no force closure"),
             (record(**dropped), "not held after the lift"),  # grasped at the end
             (record(shake_success=False, error="RuntimeError: y"), "an error in the pushes"),
             # The judge's limits are 15° (0.262 rad) and 2 cm; a turn is told before a shift.
             (record(shake_success=False, worst_turn_rad=0.27, worst_shift_m=0.03),
              "turned in the grip"),
             (record(shake_success=False, worst_shift_m=0.021), "slid in the grip"),
             (record(shake_success=False), "let go in a push")]
    for r, reason in cases:
        assert failure(r) == reason, r
    records = [r for r, _ in cases] + [record(**dropped)]
    counted = failures(records)
    assert counted["not held after the lift"] == 2 and sum(counted.values()) == 9
    assert list(counted)[:2] == ["failed with an error", "no finger on it"]  # the trial's order
    result = {"object": "thing", "failures": {"no force closure": 3, "turned in the grip": 1}}
    assert failures_text(result) == "3 no force closure, 1 turned in the grip"
    rows = [dict(object="thing", lift_success_rate=0.5, shake_success_rate=0.25,
                 lift_ci95=[0.2, 0.8], shake_ci95=[0.1, 0.6], failed_simulations=0,
                 per_trial=[], failures=result["failures"])]
    table = summary_table(rows)
    assert table.splitlines()[-2:] == ["why the failed trials failed:",
                                       "  thing          3 no force closure, 1 turned in the grip"]


class _TimedPolicy:
    """Wraps a policy and keeps the times it was asked at (in this process: serial trials)."""

    asked = []

    def __init__(self, inner):
        self.inner, self.name = inner, inner.name
        self.trained = inner.trained

    def reset(self, seed):
        self.inner.reset(seed)

    def act(self, time_s, state, grasped=False):
        _TimedPolicy.asked.append(round(time_s, 9))
        return self.inner.act(time_s, state, grasped)


def test_a_policy_decides_at_the_period_and_approaches_at_the_speed_it_was_trained_at(
        tmp_path, capsys):
    import json

    from grasp.actions import ACTION_NAMES
    from grasp.cli import main
    from grasp.config import config_to_yaml
    from grasp.evaluation import config_for_policy, evaluate, make_policy
    from grasp.objects import resolve_object
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES, STATE_SIZE

    trained = load_config()
    trained.decision_period_s = 0.5
    trained.controller.approach_speed_m_per_s = 0.24
    trained.controller.tall_height_m = 0.2  # the box, 10 cm, is brought where it always is
    trained.controller.tall_grasp_centre_m = [0.045, 0.0]
    trained.controller.firm_pinch_width_m = 0.03  # nor is it pinched
    trained.scene.reach_depth_m = 0.02  # nor read by its top part
    q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.1), 1e6)
    q.add(np.zeros(STATE_SIZE))
    q.assign(0, ACTION_NAMES.index("approach"), 1.0)
    q.metadata["config_yaml"] = config_to_yaml(trained)
    q.save(tmp_path / "slow.npz")
    del q.metadata["config_yaml"]  # a file that keeps no config: the evaluation's period
    q.save(tmp_path / "plain.npz")

    config = load_config()  # decides every 0.1 s
    config.evaluation.episode_time_s = 2.0
    config.evaluation.standard_shake_time_s = 0.0
    for name, period, speed, times in (
            ("slow", 0.5, 0.24, [0.0, 0.5, 1.0, 1.5]),
            ("plain", 0.1, 0.12, [round(0.1 * k, 9) for k in range(20)])):
        policy = make_policy(str(tmp_path / f"{name}.npz"), config)
        assert config_for_policy(config, policy).controller.approach_speed_m_per_s == speed
        _TimedPolicy.asked = []
        result = evaluate(config, resolve_object("box"), _TimedPolicy(policy), 1, 3, workers=1,
                          out=lambda _: None)
        assert (result["decision_period_s"], result["approach_speed_m_per_s"]) == (period, speed)
        assert (result["tall_height_m"], result["tall_grasp_centre_m"]) == (
            (0.2, [0.045, 0.0]) if name == "slow" else (0.125, [0.05, 0.0]))
        assert result["firm_pinch_width_m"] == (0.03 if name == "slow" else 0.045)
        assert result["tall_finger_speed_rad_per_s"] == 1.5  # the config's, both trained so
        assert result["rim_pinch_height_m"] == 0.058  # so too
        assert result["reach_depth_m"] == (0.02 if name == "slow" else 0.03)
        assert _TimedPolicy.asked == times
    # The caller's config is left as it was.
    assert (config.decision_period_s, config.controller.approach_speed_m_per_s) == (0.1, 0.12)

    # The command line says so, and the record keeps it.
    (tmp_path / "short.yaml").write_text(
        "evaluation: {episode_time_s: 1.0, standard_shake_time_s: 0.0}\n")
    out = tmp_path / "slow.json"
    assert main(["eval", "--policy", str(tmp_path / "slow.npz"), "--config",
                 str(tmp_path / "short.yaml"), "--trials", "1", "--json", str(out)]) == 0
    said = capsys.readouterr().out
    assert "decides every 0.5 s, as it was trained (the config's decision_period_s is 0.1 s)" \
        in said
    assert "approaches at 0.24 m/s, as it was trained (the config's " \
        "controller.approach_speed_m_per_s is 0.12 m/s)" in said
    record = json.loads(out.read_text())
    assert (record["decision_period_s"], record["approach_speed_m_per_s"]) == (0.5, 0.24)


def test_a_policy_reads_an_objects_turn_and_lands_as_it_was_trained_to():
    # The reading travels with the policy's config: a file trained with a ratio of 0 is
    # evaluated with 0 whatever the evaluation's config says, and a file written before the
    # option (its config lacks the field) read every object in its own frame, as 0 does; so
    # does the grasp centre the approach lands on, under the finger roots before the option.
    from grasp.actions import ACTION_NAMES
    from grasp.config import config_to_yaml
    from grasp.evaluation import GreedyPolicy, config_for_policy
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES, STATE_SIZE

    config = load_config()
    # The evaluation's config says: turns with the palm still, no low pinch.
    config.controller.turn_clearance_m = config.controller.low_pinch_depth_m = 0.0
    config.controller.wide_close_width_m = 0.0  # ... and closes on a wide object as on any
    config.controller.wide_press_m = 0.0  # ... and lands on it as on any
    config.controller.tall_height_m = 0.0  # ... and brings a tall one where it brings any
    config.controller.tall_finger_speed_rad_per_s = 0.0  # ... and closes on it as on any
    config.controller.firm_pinch_width_m = 0.0  # ... and pinches a pen as anything
    config.controller.rim_pinch_height_m = 0.0  # ... and lands on a ring as on anything
    config.scene.reach_depth_m = 0.0  # ... and reads the reach of the whole object
    readings, halves, centres, climbs, pinches, wides, presses, talls, firms, depths = \
        [], [], [], [], [], [], [], [], [], []
    tall_speeds, rims = [], []
    for text in (None, "framed", "before"):
        q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.1), 1.0)
        trained = load_config()
        trained.scene.elongated_ratio = 0.0 if text == "framed" else 2.0
        trained.controller.grasp_centre_m = [0.07, 0.01] if text == "framed" else [0.06, 0.0]
        trained.controller.turn_clearance_m = 0.045
        trained.controller.low_pinch_depth_m = 0.05
        trained.controller.wide_close_width_m = 0.075
        trained.controller.wide_press_m = 0.01
        trained.controller.tall_height_m = 0.12
        trained.controller.tall_grasp_centre_m = [0.045, 0.0]
        trained.controller.tall_finger_speed_rad_per_s = 1.2
        trained.controller.firm_pinch_width_m = 0.04
        trained.controller.rim_pinch_height_m = 0.055
        trained.scene.reach_depth_m = 0.05
        if text is not None:
            q.metadata["config_yaml"] = config_to_yaml(trained)
        if text == "before":
            lines = q.metadata["config_yaml"].splitlines()
            q.metadata["config_yaml"] = "\n".join(
                line for line in lines if "elongated_ratio" not in line
                and "half_turn" not in line and "grasp_centre_m" not in line
                and "turn_clearance_m" not in line and "low_pinch_depth_m" not in line
                and "wide_close_width_m" not in line and "wide_press_m" not in line
                and "tall_" not in line and "firm_pinch_width_m" not in line
                and "reach_depth_m" not in line and "rim_pinch_height_m" not in line)
        acting = config_for_policy(config, GreedyPolicy(q))
        readings.append(acting.scene.elongated_ratio)
        halves.append((acting.scene.elongated_half_turn, acting.scene.symmetric_half_turn))
        centres.append(acting.controller.grasp_centre_m)
        climbs.append(acting.controller.turn_clearance_m)
        pinches.append(acting.controller.low_pinch_depth_m)
        wides.append(acting.controller.wide_close_width_m)
        presses.append(acting.controller.wide_press_m)
        talls.append((acting.controller.tall_height_m, acting.controller.tall_grasp_centre_m))
        tall_speeds.append(acting.controller.tall_finger_speed_rad_per_s)
        firms.append(acting.controller.firm_pinch_width_m)
        depths.append(acting.scene.reach_depth_m)
        rims.append(acting.controller.rim_pinch_height_m)
    assert readings == [2.0, 0.0, 0.0]
    # Its turns climb, and it pinches a rod lying, as it was trained to, whatever the
    # evaluation's config says; a file from before the options did neither.
    assert climbs == [0.0, 0.045, 0.0]
    assert pinches == [0.0, 0.05, 0.0]
    assert wides == [0.0, 0.075, 0.0]  # and closes on a wide object as it was trained to
    assert presses == [0.0, 0.01, 0.0]  # and lands on one so
    # ... and brings a tall object where it was trained to (a file from before: as any).
    assert [height for height, _ in talls] == [0.0, 0.12, 0.0]
    assert talls[1][1] == [0.045, 0.0]
    assert tall_speeds == [0.0, 1.2, 0.0]  # ... and closes on it at the fingers' speed it was
    assert firms == [0.0, 0.04, 0.0]  # ... and pinches a thin upright firmly so
    assert depths == [0.0, 0.05, 0.0]  # ... and reads a bottle by its neck so
    assert rims == [0.0, 0.055, 0.0]  # ... and pinches a ring's rim so
    # An elongated or symmetric object's turn read modulo a half turn, but by a file from
    # before the options.
    assert halves == [(True, True), (True, True), (False, False)]
    assert centres == [[0.06, 0.0], [0.07, 0.01], [0.045, 0.0]]
    # The evaluation's own config is left alone.
    assert config.scene.elongated_ratio == 2.0 and config.controller.grasp_centre_m == [0.06, 0.0]


def test_a_policy_reads_a_square_objects_turn_modulo_a_quarter_turn_as_it_was_trained_to():
    from grasp.actions import ACTION_NAMES
    from grasp.config import config_to_yaml
    from grasp.evaluation import GreedyPolicy, config_for_policy
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES, STATE_SIZE

    config = load_config()  # the evaluation's: the option off, as shipped
    assert not config.scene.symmetric_quarter_turn
    acting = []
    for text in ("on", "off", "before"):
        q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.1), 1.0)
        trained = load_config()
        trained.scene.symmetric_quarter_turn = text == "on"
        q.metadata["config_yaml"] = config_to_yaml(trained)
        if text == "before":  # a file written before the option: its config lacks the field
            q.metadata["config_yaml"] = "\n".join(
                line for line in q.metadata["config_yaml"].splitlines()
                if "symmetric_quarter_turn" not in line)
        acting.append(config_for_policy(config, GreedyPolicy(q)).scene.symmetric_quarter_turn)
    assert acting == [True, False, False]


class _OpensFromDecision:
    """A replayable policy: the rules' choices, then `open` from decision `k` on."""

    replayable = True

    def __init__(self, rules, k, name):
        self.rules, self.k, self.name, self.trained = rules, k, name, rules.trained

    def reset(self, seed):
        self.rules.reset(seed)
        self.decisions = 0

    def act(self, time_s, state, grasped=False):
        from grasp.actions import action_index

        self.decisions += 1
        choice = self.rules.act(time_s, state, grasped)
        return action_index("open") if self.decisions > self.k else choice


def test_a_policy_that_decides_as_one_before_it_gets_that_trial_and_no_other():
    """The demo's rules decide as the policy trained from them on most draws: their trial is
    that policy's, not simulated again. Each record equals the one the policy's own evaluation
    gives, the standard test as its own judge asks."""
    from grasp.evaluation import Batch, evaluate, evaluate_batches, replays, rules_policy
    from grasp.objects import resolve_object

    config = load_config()
    config.evaluation.episode_time_s = 2.5
    config.evaluation.standard_shake_time_s = 0.3
    box = resolve_object("box")
    plain = JudgeSettings(standard_push_time_s=0.0)
    first = rules_policy(config)
    same = rules_policy(config)
    same.name = "same"
    late = _OpensFromDecision(rules_policy(config), 12, "late")
    batches = [Batch(box, first, 2, 5), Batch(box, same, 2, 5, judge=plain),
               Batch(box, late, 2, 5, judge=plain)]
    shared = list(evaluate_batches(config, batches, workers=1))
    assert [r["replayed_from"] for r in shared] == [{}, {"rules": 2}, {}]
    alone = [evaluate(config, b.source, b.policy, b.trials, b.seed, workers=1,
                      out=lambda line: None, judge=b.judge) for b in batches[1:]]
    assert [r["per_trial"] for r in shared[1:]] == [r["per_trial"] for r in alone]
    assert all(r["replayed_from"] == {} for r in alone)
    # The replayed records are the first policy's trials, but for the standard test, which
    # the first ran (a lifted box: six directions) and the second's judge does not ask for.
    for mine, theirs in zip(shared[1]["per_trial"], shared[0]["per_trial"]):
        assert theirs["lift_success"] and len(theirs["standard_shake"]) == 6
        assert mine == dict(theirs, standard_shake_success=None, standard_shake=None)
    # The policy that opens its hand from decision 12 decides otherwise from there: its own
    # trial, which ends with nothing held.
    assert not any(r["lift_success"] for r in shared[2]["per_trial"])
    # What `replays` reads: a trace the policy makes alike, or not.
    from grasp.state import STATE_SIZE

    first.reset(1)
    trace = [(0.0, np.zeros(STATE_SIZE), False, first.act(0.0, np.zeros(STATE_SIZE)))]
    assert replays(same, trace, 1) and not replays(_OpensFromDecision(same, 0, "x"), trace, 1)
