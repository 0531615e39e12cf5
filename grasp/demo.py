"""`grasp demo`: train on the box, freeze, compare five policies on box, mug and banana.

Steps, all into DIR (default reports/demo):
1. training on the box from the initiation set with the config's strategy rules
   (grasp.training.train): DIR/policy.npz, DIR/episodes.jsonl, DIR/config.yaml,
   DIR/validation.jsonl (the frozen policy on a validation set at every checkpoint);
2. training with no strategy rules at all, the paper's learner alone, deciding every
   `demo.alone_decision_period_s` for `demo.alone_episodes`, approaching at
   `demo.alone_approach_speed_m_per_s`: DIR/policy_alone.npz,
   DIR/episodes_alone.jsonl, DIR/config_alone.yaml, DIR/validation_alone.jsonl;
3. the ablation: `learned` (rules and training), `learned-alone`, `rules` (the strategies
   alone, untrained), `scripted` and `random`, each on every object and condition of `demo`,
   the same seeded draws for all: DIR/eval/<policy>_<object>_<condition>.json, and for the
   pairs that matter the draws won and lost and an exact sign test; then the learned and the
   scripted policy on the test set (objects never trained on, `demo.test_set`):
   DIR/eval/test_set/<policy>_<object>.json;
4. a meshcat recording of trial 0 of the learned policy on each object (static), and on the
   first object moving: DIR/<object>.html, DIR/<object>_moving.html;
5. timings measured in this run: DIR/summary.json; then the page: DIR/index.html
   (grasp.report, which `grasp report DIR` reruns from these files alone).
"""

import copy
import dataclasses
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from grasp.atomic import write_atomically
from grasp.bench import time_held_grasp_quality
from grasp.config import DEMO_POLICIES, load_config
from grasp.evaluation import (Batch, GreedyPolicy, JudgeSettings, RandomPolicy,
                              ScriptedPolicy, deepest_penetration_m, evaluate_batches,
                              evaluation_pool, judge_settings, record_trial, rules_policy,
                              summary_row, trained_settings)
from grasp.launch import process_environment
from grasp.objects import ObjectModelError, resolve_object, resolve_objects, test_set_names
from grasp.qfunction import QFunction
from grasp.report import (decisions_per_s, read_episodes, target_verdicts,
                          write_report)
from grasp.significance import paired_comparison, pooled
from grasp.training import RunFiles, run_files_in, train

ALONE_FILES = RunFiles.named("alone")
# Issue targets by policy and object/condition (lift, shake): printed beside the results,
# never used to change them.
TARGETS = {
    "learned": {"box/static": {"lift": 0.95, "shake": 0.90},
                "mug/static": {"lift": 0.95, "shake": 0.90},
                "banana/static": {"lift": 0.95, "shake": 0.80},
                "box/moving": {"lift": 0.80}, "mug/moving": {"lift": 0.80},
                "banana/moving": {"lift": 0.80}},
    "learned-alone": {"box/static": {"lift": 0.90}, "mug/static": {"lift": 0.80}},
    "scripted": {"box/static": {"shake": 0.90}, "mug/static": {"shake": 0.90}},
}
# The comparisons that say what learning buys: (first, second), on the same draws.
PAIRS = (("learned", "rules"), ("learned-alone", "scripted"), ("learned", "scripted"))

# `grasp demo --quick`: the same steps, small (a first look, not results): short training,
# one trial per policy and object, at rest only, simulated at training's coarser step.
QUICK = {"episodes": 8, "episodes_per_round": 4, "value_iteration_depth": 1,
         "initiation_states": 2, "checkpoint_every": 8, "validation_trials": 2,
         "trials": 1, "moving_trials": 1, "conditions": ["static"],
         "test_set_objects": 3, "test_set_trials": 1}


SUMMARY = "summary.json"


def run_files(out_dir) -> list:
    """The files of a demo run that `out_dir` already holds (its summary, its two runs)."""
    out_dir = Path(out_dir)
    summary = [out_dir / SUMMARY] if (out_dir / SUMMARY).exists() else []
    return summary + run_files_in(out_dir) + run_files_in(out_dir, ALONE_FILES)


def alone_config(config):
    """The learner alone: no strategy rules, deciding every `demo.alone_decision_period_s`
    for `demo.alone_episodes` (with as many validation checkpoints as the run with rules),
    approaching at `demo.alone_approach_speed_m_per_s`.
    `reach` is there to let the rules speak beyond what was learned; with no rules, the
    learned values are read at any distance."""
    alone = copy.deepcopy(config)
    L, demo = alone.learner, config.demo
    L.strategies = []
    L.reach = math.inf
    if demo.alone_decision_period_s > 0:
        alone.decision_period_s = demo.alone_decision_period_s
    if demo.alone_approach_speed_m_per_s > 0:
        alone.controller.approach_speed_m_per_s = demo.alone_approach_speed_m_per_s
    if demo.alone_episodes > 0:
        checkpoints = max(1, config.learner.episodes // config.learner.checkpoint_every)
        L.episodes = demo.alone_episodes
        L.checkpoint_every = max(1, L.episodes // checkpoints)
    return alone


def make_quick(config):
    """Shrinks training and trials for a first look (`--quick`)."""
    L, d = config.learner, config.demo
    L.episodes, L.episodes_per_round = QUICK["episodes"], QUICK["episodes_per_round"]
    L.value_iteration_depth = min(L.value_iteration_depth, QUICK["value_iteration_depth"])
    L.initiation_set = L.initiation_set[:QUICK["initiation_states"]]
    L.checkpoint_every = QUICK["checkpoint_every"]
    L.validation_trials = min(L.validation_trials, QUICK["validation_trials"])
    d.trials, d.moving_trials = QUICK["trials"], QUICK["moving_trials"]
    d.conditions = [c for c in d.conditions if c in QUICK["conditions"]] or QUICK["conditions"]
    d.test_set = (d.test_set or list(test_set_names()))[:QUICK["test_set_objects"]]
    d.test_set_trials = min(d.test_set_trials, QUICK["test_set_trials"])
    d.alone_episodes = 0  # as many as the run with rules
    if L.time_step_s > 0:
        config.plant.time_step = L.time_step_s
    return config


def trials_for(policy, condition, demo):
    """Every policy runs `demo.trials` at rest; on the moving condition the policies with
    targets there (`demo.moving_target_policies`) run as many, the others
    `demo.moving_trials`."""
    if condition == "static" or policy in demo.moving_target_policies:
        return demo.trials
    return demo.moving_trials


def run_demo(out_dir, config_path=None, quick=False, out=print, adjust=None):
    """The demo into out_dir; `adjust(config)`, when given, changes the loaded config (the
    command line's --workers and --backend) and validates it."""
    started = time.perf_counter()
    out_dir = Path(out_dir)
    config = load_config(config_path)
    if quick:
        make_quick(config)
    if adjust is not None:
        adjust(config)
    demo = config.demo
    for field, name in (("demo.train_object", demo.train_object),
                        *(("demo.objects", name) for name in demo.objects)):
        try:
            resolve_object(name)  # a bad name stops here, before any work
        except ObjectModelError as e:
            raise ObjectModelError(f"{field}: {e}") from None
    try:
        test_set = resolve_objects(demo.test_set) if demo.test_set_trials > 0 else []
    except ObjectModelError as e:
        raise ObjectModelError(f"demo.test_set: {e}") from None
    config.scene.object = demo.train_object
    # From here the folder is this run's: an earlier summary would describe other policies.
    (out_dir / SUMMARY).unlink(missing_ok=True)
    timing = {}

    out(f"[1/5] training on {demo.train_object} with the strategy rules: "
        f"{describe_training(config)}")
    t0 = time.perf_counter()
    train(config, out_dir, progress=lambda line: out(f"  {line}"))
    timing["training_s"] = time.perf_counter() - t0
    out(f"[2/5] training on {demo.train_object}, no strategy rules (learned alone): "
        f"{describe_training(alone_config(config))}")
    t0 = time.perf_counter()
    train(alone_config(config), out_dir, progress=lambda line: out(f"  {line}"),
          files=ALONE_FILES)
    timing["training_alone_s"] = time.perf_counter() - t0
    # Frozen: what a user would load.
    q = QFunction.load(out_dir / RunFiles().policy)
    q_alone = QFunction.load(out_dir / ALONE_FILES.policy)
    policies = {"learned": GreedyPolicy(q, name="learned"),
                "learned-alone": GreedyPolicy(q_alone, name="learned-alone"),
                "rules": rules_policy(config), "scripted": ScriptedPolicy(),
                "random": RandomPolicy()}

    out(f"[3/5] evaluating {', '.join(DEMO_POLICIES)} on {', '.join(demo.objects)} "
        f"({', '.join(demo.conditions)}), seed {demo.seed}")
    t0 = time.perf_counter()
    (out_dir / "eval").mkdir(parents=True, exist_ok=True)
    # One pool for every evaluation: each worker builds an object's diagram once.
    with evaluation_pool(config, most=max(demo.trials, demo.test_set_trials)) as pool:
        evaluations, test_set_results = _evaluate_all(config, demo, policies, test_set,
                                                      out_dir, pool, t0, out)
    timing["evaluation_s"] = time.perf_counter() - t0
    comparisons = compare(evaluations)

    out("[4/5] recording a trial of the learned policy on each object")
    recordings, quality_trace, steps_per_s = [], None, []
    shots = [(name, "static") for name in demo.objects]
    if "moving" in demo.conditions:
        shots.append((demo.objects[0], "moving"))
    for name, condition in shots:
        config.scene.object = name
        file = f"{name}.html" if condition == "static" else f"{name}_{condition}.html"
        record, trace, rate = record_demo_trial(config, name, policies["learned"], demo.seed,
                                                out_dir / file, condition)
        recordings.append(dict(record, object=name, condition=condition, file=file, trial=0))
        steps_per_s.append(rate)
        if condition == "static" and (quality_trace is None or name == demo.train_object):
            quality_trace = trace

    out("[5/5] timing and the report")
    episodes = read_episodes(out_dir / RunFiles().log)
    episodes_alone = read_episodes(out_dir / ALONE_FILES.log)
    timing.update({
        "episode_wall_s": float(np.mean([e["wall_s"] for e in episodes])) if episodes else 0.0,
        "decisions_per_s": decisions_per_s(episodes + episodes_alone),
        "decisions_per_s_total": decisions_per_s_total([(episodes, q), (episodes_alone, q_alone)]),
        "steps_per_s": float(np.median(steps_per_s)),
        "time_step_ms": 1000 * config.plant.time_step,
        "policy_states": len(q), "policy_query_ms": time_policy_query(q),
        "quality_ms": time_held_grasp_quality(config, demo.train_object),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "environment": process_environment()})  # the process environment it ran in
    summary = {"headline": headline(evaluations, q, q_alone, episodes, episodes_alone),
               "quick": quick,
               "evaluations": [{k: v for k, v in e.items() if k != "per_trial"}
                               for e in evaluations],
               "comparisons": comparisons, "targets": TARGETS, "recordings": recordings,
               "test_set": test_set_results,
               "quality_trace": quality_trace, "timing": timing,
               "notes": notes(evaluations, comparisons)}
    timing["demo_s"] = time.perf_counter() - started
    write_atomically(out_dir / SUMMARY, json.dumps(summary, indent=1) + "\n")
    page = write_report(out_dir)
    out(f"wrote {page}, {out_dir / RunFiles().policy} and {out_dir / ALONE_FILES.policy} in "
        f"{time.perf_counter() - started:.0f} s")
    return summary


def _evaluate_all(config, demo, policies, test_set, out_dir, pool, t0, out):
    """Every policy on every object and condition, then the test set, in one stream of trials
    (no worker waits at an evaluation's end): the results, written to out_dir/eval as each
    evaluation's last trial comes in."""
    runs = [(name, condition, policy_name) for name in demo.objects
            for condition in demo.conditions for policy_name in DEMO_POLICIES]
    ablation = [Batch(resolve_object(name), policies[policy_name],
                      trials_for(policy_name, condition, demo), demo.seed, condition,
                      demo_judge(config, policy_name, condition))
                for name, condition, policy_name in runs]
    test_set_judge = (judge_settings(config.evaluation) if demo.test_set_standard_test
                      else without_standard_test(config))
    tested = [(policy_name, Batch(source, policies[policy_name], demo.test_set_trials,
                                  demo.seed, judge=test_set_judge))
              for policy_name in ("learned", "scripted") for source in test_set]
    evaluations, test_set_results = [], []
    results = evaluate_batches(config, ablation + [b for _, b in tested], pool=pool)
    for (name, condition, policy_name), batch, result in zip(runs, ablation, results):
        write_atomically(eval_path(out_dir, policy_name, name, condition),
                         json.dumps(result, indent=1) + "\n")
        evaluations.append(result)
        out(f"  {name:7s} {condition:7s} {policy_name:13s} lift "
            f"{result['lift_success_rate']:4.0%}  shake "
            f"{result['shake_success_rate']:4.0%}  ({batch.trials} trial"
            f"{'' if batch.trials == 1 else 's'}, {time.perf_counter() - t0:.0f} s)")
    if tested:
        out(f"  the test set ({len(test_set)} objects never trained on), learned and scripted, "
            f"{demo.test_set_trials} trial{'' if demo.test_set_trials == 1 else 's'} each at "
            "rest")
    for (policy_name, _), result in zip(tested, results):
        write_atomically(out_dir / "eval" / "test_set" / f"{policy_name}_{result['object']}.json",
                         json.dumps(result, indent=1) + "\n")
        test_set_results.append(dict({k: v for k, v in result.items() if k != "per_trial"},
                                     deepest_penetration_m=deepest_penetration_m(result)))
        out(f"  {policy_name:9s}  {summary_row(result)}")
    return evaluations, test_set_results


def demo_judge(config, policy_name, condition) -> JudgeSettings:
    """The standard test runs at rest only (it tests the grasp, which the moving condition
    reaches another way), for `demo.standard_test_policies`: it more than doubles a trial's
    time."""
    if condition == "static" and policy_name in config.demo.standard_test_policies:
        return judge_settings(config.evaluation)
    return without_standard_test(config)


def without_standard_test(config) -> JudgeSettings:
    return dataclasses.replace(judge_settings(config.evaluation), standard_push_time_s=0.0)


def describe_training(config):
    L = config.learner
    return (f"value iteration depth {L.value_iteration_depth} from {len(L.initiation_set)} "
            f"starts, then {L.episodes} episodes, deciding every {config.decision_period_s:g} s, "
            f"approaching at {config.controller.approach_speed_m_per_s:g} m/s")


def eval_path(out_dir, policy, name, condition):
    return Path(out_dir) / "eval" / f"{policy}_{name}_{condition}.json"


def compare(evaluations):
    """For each pair of PAIRS and each success (shake, lift): the draws won and lost and the
    sign test, per object and condition, and pooled over all of them."""
    by = {(e["policy"], e["object"], e["condition"]): e for e in evaluations}
    cells = list(dict.fromkeys((e["object"], e["condition"]) for e in evaluations))
    out = []
    for first, second in PAIRS:
        for key in ("shake", "lift"):
            found = [(obj, condition, paired_comparison(
                by[(first, obj, condition)]["per_trial"],
                by[(second, obj, condition)]["per_trial"], key, first, second))
                for obj, condition in cells
                if (first, obj, condition) in by and (second, obj, condition) in by]
            if found:
                out.append({"first": first, "second": second, "key": key,
                            "cells": [dict(c.as_dict(), object=obj, condition=condition)
                                      for obj, condition, c in found],
                            "pooled": pooled([c for _, _, c in found], first,
                                             second).as_dict()})
    return out


def decisions_per_s_total(runs):
    """Decisions per second of training over all its processes: the runs' decisions over
    their training wall time (validation not included). runs: [(episodes, policy)]."""
    decisions = sum(e["length"] for episodes, _ in runs for e in episodes)
    wall = sum(q.metadata.get("training", {}).get("wall_s", 0.0) for _, q in runs)
    return decisions / wall if wall > 0 else 0.0


def record_demo_trial(config, name, policy, seed, html_path, condition="static"):
    """Trial 0 of the evaluation seed on a shipped object, recorded: the page's summary of its
    record, the epsilon at each decision of the episode, and its plant steps per second."""
    record, trace, rate = record_trial(config, resolve_object(name), policy, seed, html_path,
                                       condition)
    keep = ("lift_success", "shake_success", "epsilon_at_end", "time_to_grasp_s",
            "segments_in_contact", "yaw_rad", "friction", "mass_scale")
    return {k: record[k] for k in keep}, dict(trace, object=name), rate


def time_policy_query(q, repeats=200):
    """Milliseconds per greedy query of the frozen policy, at stored states jittered off."""
    if len(q) == 0:
        return 0.0
    generator = np.random.default_rng(0)
    states = q.states[generator.integers(0, len(q), repeats)]
    states = states + generator.normal(0.0, 0.5, states.shape) * q.unit_steps
    start = time.perf_counter()
    for s in states:
        q.greedy(s)
    return 1000 * (time.perf_counter() - start) / repeats


def headline(evaluations, q, q_alone, episodes, episodes_alone):
    def results(policy):
        return "; ".join(f"{e['object']} {e['condition']} {e['lift_success_rate']:.0%} / "
                         f"{e['shake_success_rate']:.0%}"
                         for e in evaluations if e["policy"] == policy)

    def grasps(rows):
        return sum(bool(e["grasped"]) for e in rows)

    def every(table):
        period = trained_settings(table).get("decision_period_s")
        return "" if period is None else f", deciding every {period:g} s"

    return (f"Trained on the box for {len(episodes)} episodes with the strategy rules "
            f"({grasps(episodes)} ending in a grasp, {len(q)} states{every(q)}) and for "
            f"{len(episodes_alone)} without them ({grasps(episodes_alone)}, {len(q_alone)} "
            f"states{every(q_alone)}). Frozen, lift / shake: learned {results('learned')}. "
            f"Learned alone: {results('learned-alone')}.")


def notes(evaluations, comparisons):
    """Plain statements of the targets missed, of where the learned policy trails the scripted
    baseline (saying whether the intervals overlap), and of what the sign tests say."""
    by = {(e["policy"], e["object"], e["condition"]): e for e in evaluations}
    out = []
    for (policy, obj, condition), e in by.items():
        for key, rate, met in target_verdicts(e, TARGETS.get(policy, {}).get(
                f"{obj}/{condition}")):
            if not met:
                out.append(f"Target missed: {key} success of the {policy} policy on the "
                           f"{obj} ({condition}) is {e[f'{key}_success_rate']:.0%}, the "
                           f"target {rate:.0%}.")
        scripted = by.get(("scripted", obj, condition))
        if policy == "learned" and scripted:
            for key in ("lift", "shake"):
                ours, theirs = e[f"{key}_success_rate"], scripted[f"{key}_success_rate"]
                if ours < theirs:
                    apart = e[f"{key}_ci95"][1] < scripted[f"{key}_ci95"][0]
                    how = ("the intervals do not overlap" if apart
                           else "within the intervals, which overlap")
                    out.append(f"Below the scripted baseline: {key} on the {obj} ({condition})"
                               f", {ours:.0%} against {theirs:.0%} ({how}).")
    alike = [(e, e.get("replayed_from", {}).get("learned", 0)) for e in evaluations
             if e["policy"] == "rules"]
    if alike:
        out.append(f"The rules alone decided as the learned policy at every decision on "
                   f"{sum(n for _, n in alike)} of {sum(e['trials'] for e, _ in alike)} draws ("
                   + ", ".join(f"{e['object']} {e['condition']} {n} of {e['trials']}"
                               for e, n in alike)
                   + "): there training changed nothing the policy does, and those trials "
                   "were run once for both.")
    for c in comparisons:
        if c["key"] != "shake":
            continue
        p = c["pooled"]
        verdict = ("better than" if p["won"] > p["lost"] and p["p_value"] < 0.05 else
                   "worse than" if p["lost"] > p["won"] and p["p_value"] < 0.05 else
                   "not told apart from")
        out.append(f"{c['first']} against {c['second']}, shake, all draws pooled: won "
                   f"{p['won']}, lost {p['lost']} of {p['trials']} (sign test p = "
                   f"{p['p_value']:.3g}): {verdict} {c['second']} at the 5% level.")
    return out
