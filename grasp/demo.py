"""`grasp demo`: train on the box, freeze, evaluate on box, mug and banana, write the report.

Steps, all into DIR (default reports/demo):
1. training on the box from the initiation set (grasp.training.train): DIR/policy.npz,
   DIR/episodes.jsonl, DIR/config.yaml;
2. the frozen greedy policy, the scripted and the random baselines, each on every object and
   condition of `demo` in the config, the same seeded trials for all: DIR/eval/*.json;
3. a meshcat recording of trial 0 of the learned policy on each object (static), and on the
   first object moving, with the grasp quality of each decision: DIR/<object>.html,
   DIR/<object>_moving.html;
4. timings measured in this run: DIR/summary.json; then the page: DIR/index.html
   (grasp.report, which `grasp report DIR` reruns from these files alone).
"""

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from grasp.atomic import write_atomically
from grasp.bench import time_held_grasp_quality
from grasp.config import load_config
from grasp.evaluation import GreedyPolicy, RandomPolicy, ScriptedPolicy, evaluate, run_trial, \
    trial_draws, trial_seed
from grasp.objects import resolve_object
from grasp.qfunction import QFunction
from grasp.report import read_episodes, target_verdicts, write_report
from grasp.training import train

# Issue targets for the learned policy (lift, shake), by object/condition: printed beside
# the results, never used to change them.
TARGETS = {"box/static": {"lift": 0.95, "shake": 0.90},
           "mug/static": {"lift": 0.95, "shake": 0.90},
           "banana/static": {"lift": 0.90, "shake": 0.80},
           "box/moving": {"lift": 0.80}, "mug/moving": {"lift": 0.80},
           "banana/moving": {"lift": 0.80}}


def run_demo(out_dir, config_path=None, out=print):
    started = time.perf_counter()
    out_dir = Path(out_dir)
    config = load_config(config_path)
    demo = config.demo
    for name in demo.objects:
        resolve_object(name)  # a bad name stops here, before any work
    config.scene.object = demo.train_object
    out(f"[1/4] training on {demo.train_object}: value iteration depth "
        f"{config.learner.value_iteration_depth} from {len(config.learner.initiation_set)} "
        f"starts, then {config.learner.episodes} episodes")
    t0 = time.perf_counter()
    q = train(config, out_dir, progress=lambda line: out(f"  {line}"))
    training_s = time.perf_counter() - t0
    q = QFunction.load(out_dir / "policy.npz")  # frozen: what a user would load
    learned = GreedyPolicy(q, name="learned")
    policies = [learned, ScriptedPolicy(), RandomPolicy()]

    out(f"[2/4] evaluating {', '.join(p.name for p in policies)} on "
        f"{', '.join(demo.objects)} ({', '.join(demo.conditions)}), seed {demo.seed}")
    t0 = time.perf_counter()
    evaluations = []
    (out_dir / "eval").mkdir(parents=True, exist_ok=True)
    for name in demo.objects:
        config.scene.object = name
        source = resolve_object(name)
        for condition in demo.conditions:
            for policy in policies:
                trials = demo.trials if policy is learned else demo.baseline_trials
                result = evaluate(config, source, policy, trials, demo.seed, condition,
                                  out=lambda line: None)
                write_atomically(out_dir / "eval" / f"{policy.name}_{name}_{condition}.json",
                                 json.dumps(result, indent=1) + "\n")
                evaluations.append(result)
                out(f"  {name:7s} {condition:7s} {policy.name:9s} lift "
                    f"{result['lift_success_rate']:4.0%}  shake "
                    f"{result['shake_success_rate']:4.0%}  ({trials} trials, "
                    f"{time.perf_counter() - t0:.0f} s)")
    evaluation_s = time.perf_counter() - t0

    out("[3/4] recording a trial of the learned policy on each object")
    recordings, quality_trace, steps_per_s = [], None, []
    shots = [(name, "static") for name in demo.objects]
    if "moving" in demo.conditions:
        shots.append((demo.objects[0], "moving"))
    for name, condition in shots:
        config.scene.object = name
        file = f"{name}.html" if condition == "static" else f"{name}_{condition}.html"
        record, trace, rate = record_trial(config, name, learned, demo.seed, out_dir / file,
                                           condition)
        recordings.append(dict(record, object=name, condition=condition, file=file, trial=0))
        steps_per_s.append(rate)
        if condition == "static" and (quality_trace is None or name == demo.train_object):
            quality_trace = trace

    out("[4/4] timing and the report")
    episodes = read_episodes(out_dir / "episodes.jsonl")
    timing = {"episode_wall_s": float(np.mean([e["wall_s"] for e in episodes]))
              if episodes else 0.0,
              "steps_per_s": float(np.median(steps_per_s)),
              "policy_states": len(q), "policy_query_ms": time_policy_query(q),
              "quality_ms": time_held_grasp_quality(config, demo.train_object),
              "training_s": training_s, "evaluation_s": evaluation_s,
              "machine": f"{platform.processor() or platform.machine()}, "
                         f"{os.cpu_count()} cores"}
    summary = {"headline": headline(evaluations, q, episodes), "evaluations":
               [{k: v for k, v in e.items() if k != "per_trial"} for e in evaluations],
               "targets": TARGETS, "recordings": recordings, "quality_trace": quality_trace,
               "timing": timing, "notes": notes(evaluations)}
    write_atomically(out_dir / "summary.json", json.dumps(summary, indent=1) + "\n")
    page = write_report(out_dir)
    out(f"wrote {page} and {out_dir / 'policy.npz'} in {time.perf_counter() - started:.0f} s")
    return summary


def record_trial(config, name, policy, seed, html_path, condition="static"):
    """Trial 0 of the evaluation seed, recorded; returns its record, the epsilon at each
    decision of the episode, and the plant steps per second it ran at."""
    from pydrake.systems.analysis import Simulator

    from grasp.diagram import make_grasp_diagram
    from grasp.recording import make_meshcat, recorder_for

    grasp = make_grasp_diagram(config, resolve_object(name), meshcat=make_meshcat())
    simulator = Simulator(grasp.diagram)
    recorder = recorder_for(grasp)
    (draw,) = trial_draws(seed, 1, config.evaluation)
    epsilon_port = grasp.diagram.GetOutputPort("epsilon")
    times, epsilon = [], []

    class Traced:
        name = policy.name

        def reset(self, s):
            policy.reset(s)

        def act(self, time_s, state):
            times.append(time_s)
            epsilon.append(float(epsilon_port.Eval(simulator.get_context())[0]))
            return policy.act(time_s, state)

    start = time.perf_counter()
    record = run_trial(grasp, simulator, Traced(), draw, config.evaluation,
                       trial_seed(seed, 0), condition, recorder=recorder)
    wall = time.perf_counter() - start
    recorder.stop_and_export(html_path)
    sim_time = simulator.get_context().get_time()
    rate = sim_time / config.plant.time_step / wall
    keep = ("lift_success", "shake_success", "epsilon_at_end", "time_to_grasp_s",
            "segments_in_contact", "yaw_rad", "friction", "mass_scale")
    return ({k: record[k] for k in keep}, {"object": name, "times_s": times,
                                           "epsilon": epsilon}, rate)


def time_policy_query(q, repeats=200):
    """Milliseconds per greedy query of the frozen policy, at stored states jittered off."""
    if len(q) == 0:
        return 0.0
    generator = np.random.default_rng(0)
    states = q.states[generator.integers(0, len(q), repeats)]
    states = states + generator.normal(0.0, 0.5, states.shape) * q.scales
    start = time.perf_counter()
    for s in states:
        q.greedy(s)
    return 1000 * (time.perf_counter() - start) / repeats


def headline(evaluations, q, episodes):
    by = {(e["policy"], e["object"], e["condition"]): e for e in evaluations}
    parts = []
    for (policy, obj, condition), e in by.items():
        if policy == "learned":
            parts.append(f"{obj} {condition}: lift {e['lift_success_rate']:.0%}, shake "
                         f"{e['shake_success_rate']:.0%}")
    grasps = sum(bool(e["grasped"]) for e in episodes)
    return (f"Trained on the box for {len(episodes)} episodes ({grasps} ending in a grasp), "
            f"{len(q)} states stored; the frozen policy: " + "; ".join(parts) + ".")


def notes(evaluations):
    """Plain statements of the targets missed and of where the learned policy trails the
    scripted baseline (saying whether the intervals overlap)."""
    by = {(e["policy"], e["object"], e["condition"]): e for e in evaluations}
    out = []
    for (policy, obj, condition), e in by.items():
        if policy != "learned":
            continue
        for key, rate, met in target_verdicts(e, TARGETS.get(f"{obj}/{condition}")):
            if not met:
                out.append(f"Target missed: {key} success of the learned policy on the "
                           f"{obj} ({condition}) is {e[f'{key}_success_rate']:.0%}, the "
                           f"target {rate:.0%}.")
        scripted = by.get(("scripted", obj, condition))
        if scripted:
            for key in ("lift", "shake"):
                ours, theirs = e[f"{key}_success_rate"], scripted[f"{key}_success_rate"]
                if ours < theirs:
                    apart = e[f"{key}_ci95"][1] < scripted[f"{key}_ci95"][0]
                    how = ("the intervals do not overlap" if apart
                           else "within the intervals, which overlap")
                    out.append(f"Below the scripted baseline: {key} on the {obj} ({condition})"
                               f", {ours:.0%} against {theirs:.0%} ({how}).")
    return out
