"""The `grasp` command: simulate, train, train-sb3, eval, merge, bench, demo and report.

Every command checks all it was given (flags, the config, the object, output paths) before it
starts; an error in it (a file, a name, a value) ends with one line on stderr that names it,
and exit status 2, with nothing written. A run is never replaced unasked (`--force`).
"""

import argparse
import math
import os
import sys
from pathlib import Path

from grasp.atomic import OutputPathError, check_output_dir, check_output_file
from grasp.config import SEED_MAX, ConfigError, load_config, validate
from grasp.evaluation import CONDITIONS
from grasp.objects import ObjectModelError, contact_defaults_note, resolve_object
from grasp.qfunction import PolicyFileError
from grasp.report import ReportError
from grasp.simulate import SCRIPTED_GRASP, SequenceError, parse_action_sequence
from grasp.workers import ClusterError, WorkerDied


class UsageError(ValueError):
    """Flags that do not go together, or that would overwrite what the user did not ask to."""


USER_ERRORS = (ConfigError, ObjectModelError, SequenceError, PolicyFileError, ReportError,
               OutputPathError, UsageError, ClusterError)


def _simulate(args):
    from grasp.diagram import make_grasp_diagram
    from grasp.recording import make_meshcat, recorder_for
    from grasp.simulate import describe, run_sequence

    if args.html:
        check_output_file(args.html, "--html")
    steps = parse_action_sequence(args.actions)
    config = load_config(args.config)
    if args.object is not None:
        config.scene.object = args.object
    if args.object_yaw_deg is not None:
        config.scene.object_yaw_rad = math.radians(args.object_yaw_deg)
    source = _object_of(config, "--object" if args.object is not None else None)
    meshcat = make_meshcat() if args.html else None
    grasp = make_grasp_diagram(config, source, meshcat=meshcat)
    recorder = recorder_for(grasp) if meshcat is not None else None
    result = run_sequence(grasp, steps, recorder=recorder)
    print(f"object {source.name}, actions {args.actions}")
    print(describe(result))
    if recorder is not None:
        size = recorder.stop_and_export(args.html)
        print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
    return 0


def _bench(args):
    from grasp.bench import run_bench

    if args.json:
        check_output_file(args.json, "--json")
    load_config(args.config)
    objects = tuple(o.strip() for o in args.objects.split(","))
    for name in objects:
        try:
            resolve_object(name)
        except ObjectModelError as e:
            raise ObjectModelError(f"--objects: {e}") from None
    run_bench(args.json, objects=objects, runs=args.runs, config_path=args.config)
    if args.json:
        print(f"wrote {args.json}")
    return 0


def _object_of(config, flag=None):
    """The scene's object, checked; a mistake names where the name came from. A user's model
    that names no contact properties is told, once, what it is given."""
    try:
        source = resolve_object(config.scene.object)
    except ObjectModelError as e:
        raise ObjectModelError(f"{flag or 'scene.object'}: {e}") from None
    if contact_defaults_note(source):
        print(contact_defaults_note(source))
    return source


def _apply_parallel(args, config):
    """--backend and --address over the config's parallel section, checked."""
    if args.backend is not None:
        config.parallel.backend = args.backend
    if args.address is not None:
        config.parallel.address = args.address
    if config.parallel.address and config.parallel.backend != "ray":
        raise UsageError(f"--address {config.parallel.address} joins a Ray cluster: it goes "
                         f"with --backend ray (the backend is {config.parallel.backend})")
    return validate(config)


def _run_to_resume(args):
    """The folder, config and progress of the run `--resume` names, or a usage error."""
    from grasp.training import checkpoint_progress, load_run_config

    out = Path(args.resume)
    if args.config:
        raise UsageError(f"--resume {out} goes on with the run's own config "
                         f"({out / 'config.yaml'}); --config cannot change it: train anew "
                         "with --config FILE --out NEW_DIR")
    if args.out and Path(args.out).resolve() != out.resolve():
        raise UsageError(f"--resume {out} writes into {out}; --out cannot move it")
    if args.force:
        raise UsageError("--force starts a run over; it does not go with --resume")
    if not (out / "config.yaml").is_file():
        raise UsageError(f"--resume {out}: not a training run (no config.yaml there)")
    check_output_dir(out, "--resume")
    return out, load_run_config(out), checkpoint_progress(out)


def _new_run(args):
    """The folder and config of a new run, refusing a folder that holds one unless --force."""
    from grasp.training import run_files_in

    if not args.out:
        raise UsageError("grasp train needs --out DIR (or --resume DIR)")
    out = check_output_dir(args.out, "--out")
    if not args.force:
        _refuse_to_replace(out, run_files_in(out), "a training run",
                           f"go on with it with --resume {out}, or start it over with --force")
    return out, load_config(args.config), None


def _train(args):
    from grasp.training import train

    out, config, done = _run_to_resume(args) if args.resume else _new_run(args)
    L = config.learner
    if args.episodes is not None:
        if done is not None and args.episodes < done.episodes:
            raise UsageError(f"--episodes {args.episodes}: the run in {out} has done "
                             f"{done.episodes} episodes already; going on needs more")
        L.episodes = args.episodes
    _apply_parallel(args, config)
    _object_of(config)  # a user's mistake stops here, not in a worker
    if done is not None and done.episodes >= L.episodes and (
            done.value_iteration_done or L.value_iteration_depth == 0):
        print(f"{out} is finished: {done.episodes} of {L.episodes} episodes done; to train "
              f"longer, grasp train --resume {out} --episodes N with N > {done.episodes}")
        return 0
    if args.resume and done is None:
        print(f"{out} has no checkpoint yet: its run starts over, with its own config")
    plan = (f"episodes {done.episodes} to {L.episodes}" if done is not None else
            f"value iteration depth {L.value_iteration_depth} from {len(L.initiation_set)} "
            f"starts, then {L.episodes} episodes")
    print(f"training on {config.scene.object}: {plan}; writing {out}")
    q = train(config, out, resume=done is not None, workers=args.workers)
    print(f"wrote {out}/policy.npz ({len(q)} states) and {out}/episodes.jsonl")
    return 0


def _train_sb3(args):
    from grasp.deep_rl import RL_EXTRA, RUN_FILES, RLExtraMissing, require_sb3, train_sb3

    out = check_output_dir(args.out, "--out")
    if not args.force:
        _refuse_to_replace(out, [out / name for name in RUN_FILES if (out / name).exists()],
                           "a deep-RL run", "start it over with --force, or pick another --out")
    config = load_config(args.config)
    _object_of(config)  # a user's mistake stops here, not in an environment process
    try:
        require_sb3()
    except RLExtraMissing:
        raise UsageError(f"train-sb3 needs Stable-Baselines3 and torch: {RL_EXTRA}") from None
    print(f"training {args.algo} on {config.scene.object} for {args.steps} steps; writing {out}")
    info = train_sb3(config, out, args.algo, args.steps, args.workers or 0, args.seed,
                     snapshot_every=args.snapshot_every)
    print(f"wrote {out}/model.zip ({info['steps']} steps on {info['environments']} "
          f"environment{'s' if info['environments'] > 1 else ''}, "
          f"{info['training_wall_s']:.0f} s); judge it with grasp eval --policy "
          f"{out}/model.zip")
    return 0


def _plural(count, noun):
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _objects_list(spec):
    """--objects: a folder's SDF files, or a comma-separated list of names and paths; each
    checked. `test_set` is the project's test set."""
    from grasp.objects import resolve_objects

    if spec == "test_set":
        names = []
    elif Path(spec).is_dir():
        names = sorted(str(p) for p in Path(spec).glob("*.sdf"))
        if not names:
            raise UsageError(f"--objects {spec}: no SDF file in that folder")
    else:
        names = [name.strip() for name in spec.split(",")]
    try:
        return resolve_objects(names)
    except ObjectModelError as e:
        raise ObjectModelError(f"--objects: {e}") from None


def _eval_objects(args, config, policy):
    import json

    from grasp.atomic import write_atomically
    from grasp.evaluation import evaluate_objects, summary_table

    if args.object is not None or args.json:
        raise UsageError("--objects writes into --out DIR; it does not go with --object or "
                         "--json")
    if not args.out:
        raise UsageError("--objects needs --out DIR for its results (one JSON per object)")
    out = check_output_dir(args.out, "--out")
    if not args.force:
        _refuse_to_replace(out, [f for f in [out / "summary.json"] if f.exists()], "results",
                           "replace them with --force, or give another --out")
    sources = _objects_list(args.objects)
    for source in sources:
        if contact_defaults_note(source):
            print(contact_defaults_note(source))
    print(f"{policy.name} on {len(sources)} objects, {args.condition}, "
          f"{_plural(args.trials, 'trial')} each, seed {args.seed}")
    results = evaluate_objects(config, sources, policy, args.trials, args.seed, args.condition,
                               workers=args.workers)
    for result in results:
        write_atomically(out / f"{result['object']}.json", json.dumps(result, indent=1) + "\n")
    summary = [{k: v for k, v in r.items() if k != "per_trial"} for r in results]
    write_atomically(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    print(summary_table(results))
    print(f"wrote {out}/summary.json and a JSON per object")
    return 0


def _standard(result) -> str:
    rate = result["standard_shake_success_rate"]
    if rate is None:
        return ""
    low, high = result["standard_shake_ci95"]
    return f", standard shake {rate:.0%} (95% {low:.0%}–{high:.0%})"


def _say_how_it_acts(policy, config):
    """A policy decides, approaches and reads objects as it was trained to; say so where the
    config differs."""
    from grasp.evaluation import POLICY_SETTINGS, config_for_policy

    acting = config_for_policy(config, policy)
    for setting in POLICY_SETTINGS:
        trained, configured = setting.of(acting), setting.of(config)
        if trained != configured:
            print(f"note: {policy.name} {setting.says} {setting.shown(trained)}, as it was "
                  f"trained (the config's {setting.path} is {setting.shown(configured)})")


def _eval(args):
    import json

    from grasp.atomic import write_atomically
    from grasp.evaluation import evaluate, failures_text, make_policy

    if args.record is not None and not args.html:
        raise UsageError("--record K chooses the trial --html FILE records; give --html too")
    if args.objects:
        if args.html:
            raise UsageError("--html records one object's trial; it goes with --object, not "
                             "--objects")
        config = _apply_parallel(args, load_config(args.config))
        policy = make_policy(args.policy, config)
        _say_how_it_acts(policy, config)
        return _eval_objects(args, config, policy)
    if args.out or args.force:
        raise UsageError("--out and --force go with --objects; one object's results go to "
                         "--json FILE")
    recorded = 0 if args.record is None else args.record
    if recorded >= args.trials:
        raise UsageError(f"--record {recorded}: the evaluation has {_plural(args.trials, 'trial')}"
                         f", numbered 0 to {args.trials - 1}")
    for flag, path in (("--json", args.json), ("--html", args.html)):
        if path:
            check_output_file(path, flag)
    if args.json and args.html and Path(args.json).resolve() == Path(args.html).resolve():
        raise UsageError(f"--json and --html name the same file, {args.json}")
    config = _apply_parallel(args, load_config(args.config))
    if args.object is not None:
        config.scene.object = args.object
    source = _object_of(config, "--object" if args.object is not None else None)
    policy = make_policy(args.policy, config)
    _say_how_it_acts(policy, config)
    result = evaluate(config, source, policy, args.trials, args.seed, args.condition,
                      workers=args.workers)
    print(f"{source.name} {args.condition}, {policy.name}: lift "
          f"{result['lift_success_rate']:.0%} (95% {result['lift_ci95'][0]:.0%}–"
          f"{result['lift_ci95'][1]:.0%}), shake {result['shake_success_rate']:.0%} (95% "
          f"{result['shake_ci95'][0]:.0%}–{result['shake_ci95'][1]:.0%}){_standard(result)} "
          f"over {_plural(args.trials, 'trial')}, seed {args.seed}")
    if result["failures"]:
        print(f"why the failed trials failed: {failures_text(result)}")
    if args.json:
        write_atomically(args.json, json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.html:
        _record(config, source, policy, args, recorded, result["per_trial"][recorded])
    return 0


def _record(config, source, policy, args, trial, evaluated):
    """Trial `trial` of the evaluation again, recorded into --html; said as its record says."""
    from grasp.evaluation import failure, record_trial

    record, _, _ = record_trial(config, source, policy, args.seed, args.html, args.condition,
                                trial)
    outcome = ("held through the pushes" if record["shake_success"] else
               "lifted, not held through the pushes" if record["lift_success"] else
               f"not lifted ({failure(record)})")
    size = Path(args.html).stat().st_size
    print(f"wrote {args.html} ({size / 1e6:.1f} MB): trial {trial}, {outcome}")
    if (record["lift_success"], record["shake_success"]) != (evaluated["lift_success"],
                                                             evaluated["shake_success"]):
        # A trial is a function of its draw and seed: this would be a bug, and is said.
        print(f"warning: the recorded trial {trial} ended otherwise than in the evaluation",
              file=sys.stderr)


def _demo(args):
    from grasp.demo import run_demo, run_files

    out = check_output_dir(args.out or (QUICK_OUT if args.quick else DEMO_OUT), "--out")
    if not args.force:
        _refuse_to_replace(out, run_files(out), "a demo run",
                           "replace it with --force, or give another --out")

    def adjust(config):
        if args.workers is not None:
            config.learner.workers = config.evaluation.workers = args.workers
        _apply_parallel(args, config)

    adjust(load_config(args.config))  # a mistake in the flags stops here, before any work
    run_demo(out, config_path=args.config, quick=args.quick, adjust=adjust)
    return 0


def _shown(setting, value) -> str:
    return "as the evaluation's config says (no config kept)" if value is None else \
        setting.shown(value)


def _merge(args):
    from grasp.actions import ACTION_NAMES
    from grasp.evaluation import POLICY_SETTINGS, trained_settings
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES

    if len(args.policies) < 2:
        raise UsageError("grasp merge needs at least two policy files to merge")
    out = check_output_file(args.out, "--out")
    if out.exists() and not args.force:
        raise UsageError(f"--out {out} exists: pass --force to replace it")
    if any(Path(p).resolve() == out.resolve() for p in args.policies):
        raise UsageError(f"--out {out} is one of the policies merged: write elsewhere")
    tables = [QFunction.load(p, expect_state_names=STATE_NAMES,
                             expect_action_names=ACTION_NAMES) for p in args.policies]
    try:
        union = QFunction.union(tables, names=args.policies)
    except ValueError as e:
        raise PolicyFileError(f"cannot merge: {e}") from None
    # The union acts as its first run did: runs that acted or read otherwise cannot join.
    settings = [trained_settings(t) for t in tables]
    first = args.policies[0]
    for name, other in zip(args.policies[1:], settings[1:]):
        for setting in POLICY_SETTINGS:
            mine, theirs = other.get(setting.path), settings[0].get(setting.path)
            if mine != theirs:
                raise PolicyFileError(
                    f"cannot merge: {name}: it {setting.says} {_shown(setting, mine)}, where "
                    f"{first} {setting.says} {_shown(setting, theirs)}")
    union.save(out)
    sizes = " + ".join(str(len(t)) for t in tables)
    print(f"wrote {out}: {len(union)} states ({sizes}) from {len(tables)} policies")
    return 0


def _report(args):
    from grasp.report import write_report

    print(f"wrote {write_report(args.run_dir)}")
    return 0


class _Parser(argparse.ArgumentParser):
    """Ends a mistake on the command line with one line, as every other mistake ends."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _count(low):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        return value
    parse.__name__ = f"a whole number >= {low}"
    return parse


def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _seed(text):
    value = _count(0)(text)
    if value > SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be at most {SEED_MAX} (Drake's random "
                                         f"generator takes 32-bit seeds), got {value}")
    return value


DEMO_OUT, QUICK_OUT = "reports/demo", "reports/demo_quick"
CONFIG_HELP = "a YAML file read over the committed defaults, grasp/configs/default.yaml " \
    "(default: none, the defaults alone)"


def _add_workers(parser, section):
    """--workers, --backend and --address: where the jobs run; results do not depend on it."""
    from grasp.workers import BACKENDS

    parser.add_argument("--workers", type=_count(0), default=None, metavar="N",
                        help="worker processes (or Ray actors), 0 = one per core of this "
                             "machine (of the Ray cluster); results do not depend on it "
                             f"(default: the config's {section}, 0)")
    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help="processes: on this machine; ray: Ray actors, on this machine or "
                             "a cluster (pip install -e '.[ray]') (default: the config's "
                             "parallel.backend, processes)")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="with --backend ray, the cluster to join: auto (the one this "
                             "machine joined with ray start) or HOST:PORT (default: the "
                             "config's parallel.address, empty: a Ray instance on this "
                             "machine for the run)")


def _refuse_to_replace(out, existing, what, instead):
    """A folder that holds `what` is not replaced unasked: one line naming its files."""
    if existing:
        names = ", ".join(f.name for f in existing[:3]) + (", ..." if len(existing) > 3 else "")
        raise UsageError(f"--out {out} already holds {what} ({names}): {instead}")


def make_parser():
    parser = _Parser(prog="grasp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    simulate = sub.add_parser(
        "simulate", help="run a fixed sequence of basis actions and record it",
        description="Runs a fixed sequence of basis actions (name:seconds,...) on the grasping "
                    "diagram, prints what happened, and optionally writes a meshcat recording "
                    "as a self-contained HTML file.")
    simulate.add_argument("--object", default=None,
                          help="a shipped object (box, mug, banana) or a path to an SDF file "
                               "with one free body (default: the config's scene.object, box)")
    simulate.add_argument("--actions", default=SCRIPTED_GRASP,
                          help="name:seconds,... (default: %(default)s)")
    simulate.add_argument("--html", default=None, metavar="FILE",
                          help="write the recording to FILE (default: no recording)")
    simulate.add_argument("--config", default=None, metavar="FILE", help=CONFIG_HELP)
    simulate.add_argument("--object-yaw-deg", type=_finite, default=None, metavar="DEG",
                          help="turn the object about the vertical (default: the config's "
                               "scene.object_yaw_rad, 0)")
    simulate.set_defaults(run=_simulate)

    bench = sub.add_parser("bench", help="time the scripted grasp; write figures as JSON",
                           description="Times the scripted grasp with every system of the "
                                       "diagram in place, against the plant alone replaying "
                                       "the same commands; then the grasp quality, the "
                                       "learner and memory. Prints the figures.")
    bench.add_argument("--json", default=None, metavar="FILE",
                       help="also write every figure to FILE as JSON (default: none)")
    bench.add_argument("--objects", default="box,mug,banana", metavar="NAMES",
                       help="comma-separated objects to time (default: %(default)s)")
    bench.add_argument("--runs", type=_count(1), default=5, metavar="N",
                       help="timed runs per object; the median is reported (default: "
                            "%(default)s)")
    bench.add_argument("--config", default=None, metavar="FILE", help=CONFIG_HELP)
    bench.set_defaults(run=_bench)

    train = sub.add_parser("train", help="train a policy from a YAML config",
                           description="Value iteration from the initiation set, then SARSA "
                                       "episodes; writes DIR/policy.npz (also the checkpoint), "
                                       "DIR/episodes.jsonl and DIR/config.yaml.")
    train.add_argument("--config", default=None, metavar="FILE", help=CONFIG_HELP)
    train.add_argument("--out", default=None, metavar="DIR",
                       help="the run's folder; one that holds a run is refused (see --resume "
                            "and --force) (no default: --out or --resume is needed)")
    train.add_argument("--resume", default=None, metavar="DIR",
                       help="go on from the last checkpoint of the run in DIR, with its own "
                            "config (DIR/config.yaml) (default: a new run, in --out)")
    train.add_argument("--force", action="store_true",
                       help="start over in an --out that holds a run, replacing it")
    train.add_argument("--episodes", type=_count(0), default=None, metavar="N",
                       help="train to N episodes in all, recorded in DIR/config.yaml "
                            "(default: the config's learner.episodes)")
    _add_workers(train, "learner.workers")
    train.set_defaults(run=_train)

    sb3 = sub.add_parser(
        "train-sb3", help="train a deep-RL baseline (DQN or PPO, Stable-Baselines3)",
        description="DQN or PPO from Stable-Baselines3 on the grasping environment "
                    "(grasp.env.GraspEnv), one environment per worker process; writes "
                    "DIR/model.zip (SB3's format; grasp eval --policy DIR/model.zip judges "
                    "it), DIR/sb3.json, DIR/config.yaml and DIR/monitor.csv. Needs pip "
                    "install -e '.[rl]'.")
    sb3.add_argument("--algo", choices=("dqn", "ppo"), required=True,
                     help="the algorithm (no default)")
    sb3.add_argument("--config", default=None, metavar="FILE", help=CONFIG_HELP)
    sb3.add_argument("--out", required=True, metavar="DIR",
                     help="the run's folder; one that holds a run is refused unless --force "
                          "(no default)")
    sb3.add_argument("--steps", type=_count(1), default=20_000, metavar="N",
                     help="environment steps (decisions) to train for (default: 20000)")
    sb3.add_argument("--workers", type=_count(0), default=0, metavar="N",
                     help="environments, each in its own process; 0 = one per core "
                          "(default: 0)")
    sb3.add_argument("--seed", type=_seed, default=0, help="the seed (default: 0)")
    sb3.add_argument("--snapshot-every", type=_count(0), default=0, metavar="N",
                     help="also save the model every N steps, as "
                          "DIR/snapshots/model_<steps>_steps.zip (default: 0, none)")
    sb3.add_argument("--force", action="store_true",
                     help="start over in an --out that holds a run, replacing it")
    sb3.set_defaults(run=_train_sb3)

    evaluation = sub.add_parser(
        "eval", help="success rates of a policy over seeded trials",
        description="Each trial draws the palm's start (±3 cm across, ±2 cm in height), the "
                    "object's yaw over the whole circle, its mass (x0.7 to x1.5) and the "
                    "hand-object friction (0.5 to 1.0) (ranges: the config's evaluation "
                    "section); the policy runs its episode; then the palm lifts and the object "
                    "is pushed along ±x, ±y, ±z (10 m/s² x its mass). Trials are numbered "
                    "from 0, on the console and in the JSON.")
    evaluation.add_argument("--policy", required=True,
                            help="a policy file (.npz from grasp train), or scripted, random, "
                                 "rules (the config's strategy rules alone, untrained)")
    evaluation.add_argument("--object", default=None,
                            help="a shipped object (box, mug, banana) or an SDF path "
                                 "(default: the config's scene.object, box)")
    evaluation.add_argument("--trials", type=_count(1), default=20, metavar="N",
                            help="trials to run (default: %(default)s)")
    evaluation.add_argument("--seed", type=_seed, default=1,
                            help="the draws' seed; trial k of a seed is the same draw for "
                                 "every policy (default: %(default)s, the demo's test draws)")
    evaluation.add_argument("--json", default=None, metavar="FILE",
                            help="write the results and every trial to FILE (default: none)")
    evaluation.add_argument("--objects", default=None, metavar="DIR_OR_LIST",
                            help="the same trials on each object of a folder of SDF files, a "
                                 "comma-separated list, or test_set (the project's test "
                                 "objects); one JSON per object and summary.json into --out, "
                                 "and a table (default: none, --object alone)")
    evaluation.add_argument("--out", default=None, metavar="DIR",
                            help="the folder for --objects' results (default: none)")
    evaluation.add_argument("--force", action="store_true",
                            help="replace the results an --out folder holds")
    evaluation.add_argument("--condition", choices=CONDITIONS, default="static",
                            help="static: the object at rest on the table; moving: it starts "
                                 "8 cm away and slides toward the hand at 0.1-0.3 m/s "
                                 "(default: %(default)s)")
    evaluation.add_argument("--html", default=None, metavar="FILE",
                            help="also record one trial (--record) as a meshcat animation that "
                                 "replays offline: the episode, the lift and the pushes, as the "
                                 "evaluation ran them (default: none)")
    evaluation.add_argument("--record", type=_count(0), default=None, metavar="K",
                            help="the trial --html records (default: 0)")
    _add_workers(evaluation, "evaluation.workers")
    evaluation.add_argument("--config", default=None, metavar="FILE", help=CONFIG_HELP)
    evaluation.set_defaults(run=_eval)

    demo = sub.add_parser(
        "demo", help="the main job on built-in defaults",
        description="Trains on the box from the initiation set with the strategy rules and "
                    "without them, freezes both policies, evaluates them beside the rules "
                    "alone and the scripted and random baselines on box, mug and banana "
                    "(static and moving) on the same draws, records a trial on each object and "
                    "writes DIR/index.html, DIR/policy.npz, DIR/policy_alone.npz and the "
                    "results under DIR.")
    demo.add_argument("--out", default=None, metavar="DIR",
                      help="the run's folder; one that holds a demo run is refused (see "
                           f"--force) (default: {DEMO_OUT}, or {QUICK_OUT} with --quick)")
    demo.add_argument("--force", action="store_true",
                      help="replace the demo run that --out holds")
    demo.add_argument("--quick", action="store_true",
                      help="the same steps with short training and a few trials, for a first "
                           "look (under three minutes on 2 cores; the page says so)")
    demo.add_argument("--config", default=None, metavar="FILE",
                      help="a YAML file read over the committed defaults (sections learner, "
                           "demo, ...; default: none)")
    _add_workers(demo, "learner.workers and evaluation.workers")
    demo.set_defaults(run=_demo)

    merge = sub.add_parser(
        "merge", help="one policy from runs trained apart",
        description="Writes one policy file that holds every stored state of the policies "
                    "given (runs trained apart: other seeds, other machines), each with its "
                    "values and tries. With the shipped read (learner.neighbours > 1) a "
                    "state's values then average the evidence of every run near it. The "
                    "policies must read alike: the same state and action names, scales, "
                    "novelty threshold, reach, neighbours, kernel width and read, and strategy "
                    "rules.")
    merge.add_argument("policies", nargs="+", metavar="POLICY",
                       help="two or more policy files (.npz from grasp train)")
    merge.add_argument("--out", required=True, metavar="FILE",
                       help="the merged policy file (no default)")
    merge.add_argument("--force", action="store_true", help="replace --out if it exists")
    merge.set_defaults(run=_merge)

    report = sub.add_parser("report", help="rebuild the HTML report of a run directory",
                            description="Writes RUN_DIR/index.html from the files a run wrote "
                                        "there: a grasp demo run (summary.json, the training "
                                        "logs, config.yaml, the recordings), or a grasp train "
                                        "run (episodes.jsonl, config.yaml, validation.jsonl): "
                                        "its learning curves.")
    report.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by grasp demo "
                                                           "or grasp train")
    report.set_defaults(run=_report)
    return parser


def main(argv=None):
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except USER_ERRORS as e:
        print(f"grasp {args.command}: error: {e}", file=sys.stderr)
        return 2
    except WorkerDied as e:  # not the user's input: a fault of the run, reported, exit 3
        print(f"grasp {args.command}: error: {e}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        resume = " (grasp train --resume DIR goes on from its last checkpoint)" \
            if args.command == "train" else ""
        print(f"grasp {args.command}: interrupted{resume}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the output's reader went away (| head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
