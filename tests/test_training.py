"""Training: value iteration and SARSA raise the return; one seed gives one Q, serial or
parallel; a run resumes to the same result; strategy rules steer the greedy action."""

import json

import numpy as np
import pytest

from grasp.actions import ACTION_NAMES, action_index
from grasp.cli import main
from grasp.config import PAPER_CONFIG, InitiationState, load_config
from grasp.evaluation import training_draw
from grasp.strategy import StrategyError, parse_rule
from grasp.learner import LearningSettings
from grasp.qfunction import QFunction
from grasp.reward import TERM_NAMES
from grasp.state import STATE_NAMES, STATE_SIZE
from grasp.training import (EpisodeResult, TrainingWorld, apply_episode, episode_condition,
                            make_qfunction, train)


def tiny_config(episodes=4):
    config = load_config()
    L = config.learner
    L.initiation_set = L.initiation_set[:2]
    L.value_iteration_depth = 1
    L.episodes = episodes
    L.episode_time_s = 1.0
    L.episodes_per_round = 2
    L.checkpoint_every = 2
    L.exploration = 0.3
    L.seed = 5
    L.validation_trials = 0
    return config


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return train(tiny_config(), out, workers=1, progress=lambda *a: None), out


def without_strategies():
    """The defaults less the shipped strategy rules, whose amounts would decide every choice."""
    config = load_config()
    config.learner.strategies = []
    return config


def test_one_seed_gives_one_q_serial_and_parallel(serial_run, tmp_path):
    q_serial, _ = serial_run
    q_again = train(tiny_config(), tmp_path / "again", workers=1, progress=lambda *a: None)
    q_parallel = train(tiny_config(), tmp_path / "parallel", workers=2,
                       progress=lambda *a: None)
    for other in (q_again, q_parallel):
        np.testing.assert_array_equal(other.states, q_serial.states)
        np.testing.assert_array_equal(other.values, q_serial.values)
    assert len(q_serial) > 6


def test_a_stopped_run_resumes_to_the_same_result(serial_run, tmp_path):
    q_serial, out = serial_run
    train(tiny_config(), tmp_path, workers=1, progress=lambda *a: None, stop_after_episodes=2)
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2
    q = train(tiny_config(), tmp_path, resume=True, workers=1, progress=lambda *a: None)
    np.testing.assert_array_equal(q.values, q_serial.values)
    def records(path):
        rows = [json.loads(line) for line in path.read_text().splitlines()]
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]
    assert records(tmp_path / "episodes.jsonl") == records(out / "episodes.jsonl")


def test_training_raises_the_greedy_return(tmp_path):
    """The paper's learner: the frozen greedy policy from a start above the box, before and
    after 8 episodes."""
    config = load_config(PAPER_CONFIG)
    config.learner.strategies = []
    config.learner.reach = 100.0  # what it learned speaks wherever the frozen run goes
    L = config.learner
    L.initiation_set = [InitiationState([0.0, 0.0, 0.04])]
    L.value_iteration_depth, L.episodes, L.episode_time_s = 0, 8, 2.0
    L.episodes_per_round, L.exploration, L.seed = 1, 0.1, 1
    q = train(config, tmp_path, workers=1, progress=lambda *a: None)
    world = TrainingWorld(config)
    before = world.run_episode(make_qfunction(config), 0, 1, 0, training=False)
    after = world.run_episode(q, 0, 1, 0, training=False)
    assert ACTION_NAMES[before.decisions[0][1]] == "hold"  # an empty function does nothing
    assert after.total > before.total + 0.1
    # Frozen, the policy leaves the function as it was.
    assert world.run_episode(q, 0, 1, 0, training=False).total == after.total


def test_a_rule_changes_the_greedy_action_where_it_holds_and_nowhere_else():
    config = without_strategies()
    q = make_qfunction(config)
    low, high = np.zeros(STATE_SIZE), np.zeros(STATE_SIZE)
    low[2], high[2] = 0.05, 0.10  # p_PO_z
    i, _ = q.index_for(low)
    j, _ = q.index_for(high)
    assert q.greedy(low) == q.greedy(high) == 0
    changed = q.inject(parse_rule("p_PO_z < 0.06", "close", 2.0))
    assert changed == 1
    assert q.greedy(low) == action_index("close") and q.greedy(high) == 0
    # States stored later in the region get it too, once.
    k, added = q.index_for(np.concatenate([[0.0, 0.02, 0.055], np.zeros(STATE_SIZE - 3)]))
    assert added and q.values[k, action_index("close")] == 2.0


def test_a_rule_is_judged_at_the_state_queried_not_at_its_stored_neighbour():
    config = without_strategies()
    config.learner.reach = 100.0  # the neighbour's values reach the query state
    q = make_qfunction(config)
    stored = np.zeros(STATE_SIZE)
    stored[2] = 0.10  # p_PO_z
    i, _ = q.index_for(stored)
    q.assign(i, action_index("open"), 1.0)
    q.inject(parse_rule("p_PO_z < 0.06", "close", 2.0))
    near = stored.copy()
    near[2] = 0.05  # 5 scale units away: the stored state above stands for it
    assert q.nearest(near)[0] == i
    assert q.greedy(stored) == action_index("open")
    assert q.greedy(near) == action_index("close")
    np.testing.assert_allclose(q.q(near)[[action_index("open"), action_index("close")]],
                               [1.0, 2.0])


def test_a_rule_steers_the_choice_but_does_not_leak_into_learned_values():
    q = make_qfunction(without_strategies())
    before, after = np.zeros(STATE_SIZE), np.zeros(STATE_SIZE)
    before[2], after[2] = 0.10, 0.05
    i, _ = q.index_for(before)
    j, _ = q.index_for(after)
    q.inject(parse_rule("p_PO_z < 0.06", "close", 100.0))
    settings = LearningSettings(learning_rate=1.0, discount=0.9)
    close = action_index("close")
    # A SARSA episode: approach from `before`, reward 1, then close at `after` (terminal 0).
    result = EpisodeResult(index=0, start=0, decisions=[(before, action_index("approach"), None),
                                                        (after, close, 1.0)],
                           final_reward=0.0, terms=np.zeros(5), total=1.0, grasped=False,
                           end="time limit", max_epsilon=0.0, wall_s=0.0, sim_s=0.0)
    apply_episode(q, result, settings)
    # Learned: Q(before, approach) = 1 + 0.9 · 0 (the learned value of close at `after`), not
    # 1 + 0.9 · 100; the rule still makes close the choice at `after`.
    assert q.learned_values(i)[action_index("approach")] == pytest.approx(1.0)
    assert q.greedy(after) == close and q.q(after)[close] == pytest.approx(100.0)


def test_learned_values_reach_only_so_far_and_the_rules_speak_beyond(tmp_path):
    config = without_strategies()
    assert config.learner.reach == 2.0 and config.learner.novelty_threshold == 1.0
    q = make_qfunction(config)
    stored = np.zeros(STATE_SIZE)
    stored[2] = 0.03  # p_PO_z, where the rule below holds
    i, _ = q.index_for(stored)
    q.assign(i, action_index("open"), 5.0)
    q.inject(parse_rule("p_PO_z > 0.025", "close", 1.0))
    near, far = stored.copy(), stored.copy()
    near[0], far[0] = 0.015, 0.03  # p_PO_x: 1.5 and 3 scale units away
    assert q.greedy(near) == action_index("open"), "within reach: what was learned there"
    assert q.greedy(far) == action_index("close"), "beyond it: the rule alone"
    q.save(tmp_path / "q.npz")
    loaded = QFunction.load(tmp_path / "q.npz")
    assert loaded.reach == 2.0 and loaded.greedy(far) == action_index("close")
    with pytest.raises(ValueError, match="reach must be at least"):
        QFunction(q.state_names, q.action_names, q.scales, 1.0, reach=0.5)


def test_bad_rules_are_refused_with_the_name():
    with pytest.raises(StrategyError, match="unknown state variable 'height'"):
        parse_rule("height < 0.1", "close", 1.0)
    with pytest.raises(StrategyError, match="unknown state variable 'width'"):
        parse_rule("e_PO_x > width + 0.01", "close", 1.0)
    with pytest.raises(StrategyError, match="unknown action 'squeeze'"):
        parse_rule("p_PO_z < 0.1", "squeeze", 1.0)
    for bad in ("p_PO_z ~ 0.1", "e_PO_x > e_PO_y * 2", "e_PO_x > e_PO_y +",
                "e_PO_x > e_PO_y + 0.1 + 0.2"):
        with pytest.raises(StrategyError, match="is not"):
            parse_rule(bad, "close", 1.0)


def test_a_rule_compares_two_state_variables():
    """`x <op> y + c`: worked on a rod-like state reaching 10 cm along the fingers, 1 cm
    across them, 3 cm toward the wrist."""
    state = np.zeros(STATE_SIZE)
    state[STATE_NAMES.index("e_PO_x")], state[STATE_NAMES.index("e_PO_y")] = 0.10, 0.01
    state[STATE_NAMES.index("p_PO_x")] = -0.03
    cases = {"e_PO_x > e_PO_y + 0.03": True,      # 0.10 > 0.04
             "e_PO_x > e_PO_y + 0.1": False,      # 0.10 > 0.11
             "e_PO_y < e_PO_x - 0.05": True,      # 0.01 < 0.05
             "e_PO_y < e_PO_x-0.095": False,      # 0.01 < 0.005
             "e_PO_y >= e_PO_y": True,
             "p_PO_x > e_PO_y": False,            # -0.03 > 0.01
             "abs(p_PO_x) > e_PO_y": True,        # 0.03 > 0.01
             "e_PO_y < abs(p_PO_x) - 0.01": True,  # 0.01 < 0.02
             "e_PO_x > e_PO_y and p_PO_x < -0.02": True,
             "e_PO_x > e_PO_y and p_PO_x < -0.04": False}
    for where, holds in cases.items():
        assert parse_rule(where, "turn_ccw", 1.0).holds(state) is holds, where
    # Injected, it changes the stored states where it holds and no other.
    q = make_qfunction(load_config())
    across = state.copy()  # the rod turned across the fingers, and stored apart (p_PO_x)
    across[STATE_NAMES.index("e_PO_x")], across[STATE_NAMES.index("e_PO_y")] = 0.01, 0.10
    across[STATE_NAMES.index("p_PO_x")] = 0.05
    (i, _), (j, _) = q.index_for(state), q.index_for(across)
    assert i != j
    assert q.inject(parse_rule("e_PO_x > e_PO_y + 0.03", "turn_ccw", 7.0)) == 1
    turn = action_index("turn_ccw")
    assert q.values[i, turn] == 7.0 and q.values[j, turn] == 0.0


def first_grasp(q_config, tmp_path, name):
    q = train(q_config, tmp_path / name, workers=1, progress=lambda *a: None)
    lines = [json.loads(x) for x in
             (tmp_path / name / "episodes.jsonl").read_text().splitlines()]
    grasped = [r["episode"] for r in lines if r["grasped"]]
    return (grasped[0] if grasped else len(lines)), q


def test_an_injected_strategy_reaches_a_grasp_in_fewer_episodes(tmp_path):
    def config(strategies):
        c = load_config()
        L = c.learner
        # High and to the side: closing from here catches nothing; the box must be approached.
        L.initiation_set = [InitiationState([0.06, 0.0, 0.20])]
        L.value_iteration_depth = 0
        L.episodes, L.episode_time_s, L.episodes_per_round = 3, 3.0, 1
        L.exploration, L.seed = 0.0, 2  # the rules, or ties broken at random, alone decide
        L.strategies, L.validation_trials, L.start_draws = strategies, 0, False
        return c
    with_rules, _ = first_grasp(config(load_config().learner.strategies), tmp_path, "injected")
    without, _ = first_grasp(config([]), tmp_path, "plain")
    assert with_rules == 0 and without == 3, (with_rules, without)


def test_train_command_errors(tmp_path, capsys):
    assert main(["train"]) == 2
    assert "needs --out" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("learner: {strategies: [{where: 'height < 1', prefer: close, by: 1}]}\n")
    assert main(["train", "--config", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "learner.strategies[0]" in err and "height" in err
    assert main(["train", "--resume", str(tmp_path / "nothing")]) == 2
    assert not (tmp_path / "x").exists()


def three_step_episode(q):
    """Three decisions at states 10 units apart (actions 0, 1, 2): rewards 1 and 2 on the way,
    8 at the end."""
    states = [np.full(STATE_SIZE, 0.0), np.full(STATE_SIZE, 0.0), np.full(STATE_SIZE, 0.0)]
    for k, s in enumerate(states):
        s[0] = 0.1 * k  # p_PO_x, 1 cm a unit
        q.add(s)
    decisions = [(states[0], 0, None), (states[1], 1, 1.0), (states[2], 2, 2.0)]
    return EpisodeResult(index=0, start=0, decisions=decisions, final_reward=8.0,
                         terms=np.zeros(5), total=11.0, grasped=True, end="grasp",
                         max_epsilon=0.0, wall_s=0.0, sim_s=0.0)


@pytest.mark.parametrize("backward, decay, expected", [
    # The paper: one-step targets in order, from values all 0: 0.5·(1 + 0), 0.5·(2 + 0), 0.5·8.
    (False, 0.0, [0.5, 1.0, 4.0]),
    # λ-returns from the values before the episode: G2 = 8, G1 = 2 + 0.5·(0.5·0 + 0.5·8) = 4,
    # G0 = 1 + 0.5·(0 + 0.5·4) = 2; each moved half way.
    (False, 0.5, [1.0, 2.0, 4.0]),
    # Backward, each target reading its successor's new value: Q2 = 4;
    # G1 = 2 + 0.5·(0.5·4 + 0.5·8) = 5, Q1 = 2.5; G0 = 1 + 0.5·(0.5·2.5 + 0.5·5) = 2.875.
    (True, 0.5, [1.4375, 2.5, 4.0]),
])
def test_episode_credit_against_worked_values(backward, decay, expected):
    from grasp.state import STATE_NAMES, STATE_SIZE
    q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(STATE_SIZE, 0.01), 1.0)
    result = three_step_episode(q)
    apply_episode(q, result, LearningSettings(learning_rate=0.5, discount=0.5), backward, decay)
    assert [q.values[k, k] for k in range(3)] == pytest.approx(expected)


def test_a_grasp_is_rewarded_only_when_it_holds_through_the_lift(tmp_path):
    config = load_config()  # the shipped rules grasp the box from this start, unexplored
    L = config.learner
    L.initiation_set = [InitiationState([0.06, 0.0, 0.20])]
    L.value_iteration_depth, L.episodes, L.episode_time_s = 0, 1, 3.0
    L.exploration, L.start_draws, L.validation_trials = 0.0, False, 0
    L.grasp_test = "lift"
    train(config, tmp_path / "held", workers=1, progress=lambda *a: None)
    (record,) = [json.loads(x) for x in (tmp_path / "held" / "episodes.jsonl").read_text()
                 .splitlines()]
    assert record["end"] == "grasp" and record["grasp_tests"] == 1 and record["Rq"] > 0
    # The same grasp on the box made 40 times as heavy (6 kg; the evaluation draws at most 1.5
    # times its mass) slips out: wrapped by all five digits it holds 25 times (3.75 kg).
    world = TrainingWorld(config)
    plant = world.grasp.plant
    body = world.grasp.object_body
    from pydrake.multibody.tree import SpatialInertia

    def heavy_start(grasp, start_index, episode=None):
        context = TrainingWorld.start_context(world, grasp, start_index, episode)
        plant_context = plant.GetMyMutableContextFromRoot(context)
        M = body.CalcSpatialInertiaInBodyFrame(plant_context)
        body.SetSpatialInertiaInBodyFrame(plant_context, SpatialInertia(
            40 * M.get_mass(), M.get_com(), M.get_unit_inertia()))
        return context

    world.start_context = heavy_start
    result = world.run_episode(make_qfunction(config), 0, L.seed * 100003, 0)
    assert result.grasp_tests == 1 and result.end == "grasp let go"
    assert result.terms[TERM_NAMES.index("Rq")] == 0.0


def test_an_episode_names_how_it_ended():
    from grasp.episode import object_lost

    L = load_config().learner  # knocked away beyond 10 cm across; fallen 2 cm below its start
    start = np.array([0.0, 0.0, 0.05])
    assert object_lost(L, start, np.array([0.11, 0.0, 0.05])) == "knocked away"
    assert object_lost(L, start, np.array([0.06, -0.06, 0.05])) is None  # 8.5 cm across
    assert object_lost(L, start, np.array([0.0, 0.0, 0.029])) == "fell"
    assert object_lost(L, start, np.array([0.0, 0.0, 0.031])) is None
    # Nothing happens in 0.3 s with the palm 30 cm up: the episode runs out its time.
    config = load_config()
    config.learner.initiation_set = [InitiationState([0.0, 0.0, 0.30])]
    config.learner.episode_time_s, config.learner.start_draws = 0.3, False
    world = TrainingWorld(config)
    result = world.run_episode(make_qfunction(config), 0, 1, 0)
    assert result.end == "time limit" and result.error is None and len(result.decisions) == 3


def test_a_share_of_drawn_episodes_starts_moving_spread_evenly():
    assert [episode_condition(0.5, k) for k in range(4)] == ["static", "moving"] * 2
    # A quarter: episodes 3, 7, 11, ... (the share reached at each one's end).
    assert [k for k in range(12) if episode_condition(0.25, k) == "moving"] == [3, 7, 11]
    assert {episode_condition(0.0, k) for k in range(50)} == {"static"}
    assert {episode_condition(1.0, k) for k in range(50)} == {"moving"}
    assert sum(episode_condition(0.3, k) == "moving" for k in range(100)) == 30


def test_a_moving_episode_starts_sliding_and_runs_past_where_it_started():
    # Every drawn episode moving; the palm 30 cm up, out of the way: the box starts 8 cm from
    # its place, sliding toward it at the drawn speed, and is carried past it. It is not lost
    # 10 cm from where it started (the drive takes it 16 cm), only 10 cm from its place.
    config = load_config()
    L = config.learner
    L.moving_share, L.start_draws, L.episode_time_s = 1.0, True, 1.0
    config.evaluation.palm_start_from_top_m = [0.0, 0.0, 0.30]
    world = TrainingWorld(config)
    draw = training_draw(L.seed, 0, config.evaluation)
    context = world.start_context(world.grasp, 0, 0)
    object_state = world.grasp.diagram.GetOutputPort("object_state").Eval(context)
    speed = np.linalg.norm(object_state[10:12])
    assert speed == pytest.approx(draw.speed_m_per_s, rel=1e-9)
    result = world.run_episode(make_qfunction(config), 0, 1, 0)
    assert result.condition == "moving" and result.error is None
    assert result.end == "time limit" and len(result.decisions) == 10


def test_a_run_with_moving_episodes_logs_their_condition(tmp_path):
    config = tiny_config(episodes=2)
    config.learner.start_draws, config.learner.moving_share = True, 0.5
    train(config, tmp_path, workers=1, progress=lambda *a: None)
    log = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert [r.get("condition", "static") for r in log] == ["static", "moving"]
    assert "condition" not in log[0]  # a run at rest logs as it always has


def test_a_validation_trial_decided_alike_at_a_later_check_is_not_simulated_again(tmp_path):
    """Each check's validation figures are the frozen policy's on the validation draws; a
    trial whose every decision the policy at a later check still makes is that trial again
    (the simulation is a function of the actions) and is read, not run."""
    from grasp.training import _Progress, _validate, training_pool

    config = load_config()
    config.evaluation.episode_time_s = 2.0
    config.learner.validation_trials = 2
    q = make_qfunction(config)  # the rules alone
    lines = []
    path = tmp_path / "validation.jsonl"
    with training_pool(config, 1) as pool:
        before = {}
        for check in range(2):
            _validate(config, q, pool, path, _Progress(episodes=check), lines.append, before)
        # Open everywhere, by far: every trial decides otherwise from its first decision.
        q.inject(parse_rule("p_PO_z > -100", "open", 1000.0))
        _validate(config, q, pool, path, _Progress(episodes=2), lines.append, before)
        fresh = tmp_path / "fresh.jsonl"
        _validate(config, q, pool, fresh, _Progress(episodes=2), lines.append)
    checks = [json.loads(line) for line in path.read_text().splitlines()]
    rates = [c["lift_success_rate"] for c in checks]
    assert rates[0] == rates[1] > 0 and rates[2] == 0.0  # the rules lift the box, open not
    assert "2 decided as at a check before" in lines[1] and "decided" not in lines[0]
    assert "decided" not in lines[2]  # run again: the first decision differs
    assert json.loads(fresh.read_text()) == checks[2]
