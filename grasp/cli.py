"""The `grasp` command: simulate, train, eval, bench, demo and report.

Every error in what the user gave (a file, a name, a value) ends with one line on stderr that
names it, and exit status 2; no output file is left half-written.
"""

import argparse
import math
import sys

from grasp.config import ConfigError, load_config
from grasp.evaluation import CONDITIONS
from grasp.objects import ObjectModelError, resolve_object
from grasp.qfunction import PolicyFileError
from grasp.report import ReportError
from grasp.simulate import SCRIPTED_GRASP, SequenceError, parse_action_sequence
from grasp.training import WorkerDied

USER_ERRORS = (ConfigError, ObjectModelError, SequenceError, PolicyFileError, ReportError)


def _simulate(args):
    from grasp.diagram import make_grasp_diagram
    from grasp.recording import make_meshcat, recorder_for
    from grasp.simulate import describe, run_sequence

    steps = parse_action_sequence(args.actions)
    config = load_config(args.config)
    if args.object is not None:
        config.scene.object = args.object
    if args.object_yaw_deg is not None:
        config.scene.object_yaw_rad = math.radians(args.object_yaw_deg)
    source = resolve_object(config.scene.object)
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

    objects = tuple(o.strip() for o in args.objects.split(","))
    for name in objects:
        resolve_object(name)
    if args.runs < 1:
        raise ConfigError(f"--runs must be at least 1, got {args.runs}")
    run_bench(args.json, objects=objects, runs=args.runs, config_path=args.config)
    return 0


def _train(args):
    from grasp.training import load_run_config, train

    if args.resume:
        config = load_run_config(args.resume)
        out = args.resume
    else:
        if not args.out:
            raise ConfigError("grasp train needs --out DIR (or --resume DIR)")
        config = load_config(args.config)
        out = args.out
    if args.episodes is not None:
        config.learner.episodes = args.episodes
    if args.workers is not None:
        config.learner.workers = args.workers
    print(f"training on {config.scene.object}: value iteration depth "
          f"{config.learner.value_iteration_depth} from {len(config.learner.initiation_set)} "
          f"starts, then {config.learner.episodes} episodes; writing {out}")
    q = train(config, out, resume=bool(args.resume))
    print(f"wrote {out}/policy.npz ({len(q)} states) and {out}/episodes.jsonl")
    return 0


def _eval(args):
    import json

    from grasp.atomic import write_atomically
    from grasp.evaluation import evaluate, make_policy

    config = load_config(args.config)
    source = resolve_object(args.object)
    config.scene.object = args.object
    if args.trials < 1:
        raise ConfigError(f"--trials must be at least 1, got {args.trials}")
    if args.workers is not None:
        if args.workers < 0:
            raise ConfigError(f"--workers must be at least 0, got {args.workers}")
        config.evaluation.workers = args.workers
    policy = make_policy(args.policy, config)
    result = evaluate(config, source, policy, args.trials, args.seed, args.condition)
    print(f"{source.name}, {policy.name}: lift {result['lift_success_rate']:.0%} "
          f"(95% {result['lift_ci95'][0]:.0%}–{result['lift_ci95'][1]:.0%}), shake "
          f"{result['shake_success_rate']:.0%} (95% {result['shake_ci95'][0]:.0%}–"
          f"{result['shake_ci95'][1]:.0%}) over {args.trials} trials")
    if args.json:
        write_atomically(args.json, json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def _demo(args):
    from grasp.demo import run_demo

    run_demo(args.out, config_path=args.config, quick=args.quick)
    return 0


def _report(args):
    from grasp.report import write_report

    print(f"wrote {write_report(args.run_dir)}")
    return 0


def make_parser():
    parser = argparse.ArgumentParser(prog="grasp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    simulate = sub.add_parser(
        "simulate", help="run a fixed sequence of basis actions and record it",
        description="Runs a fixed sequence of basis actions (name:seconds,...) on the grasping "
                    "diagram, prints what happened, and optionally writes a meshcat recording "
                    "as a self-contained HTML file.")
    simulate.add_argument("--object", default=None,
                          help="a shipped object (box, mug, banana) or a path to an SDF file "
                               "with one free body (default: the config's, box)")
    simulate.add_argument("--actions", default=SCRIPTED_GRASP,
                          help=f"name:seconds,... (default {SCRIPTED_GRASP})")
    simulate.add_argument("--html", default=None, help="write the recording here")
    simulate.add_argument("--config", default=None, help="a YAML file over the defaults")
    simulate.add_argument("--object-yaw-deg", type=float, default=None,
                          help="turn the object about the vertical")
    simulate.set_defaults(run=_simulate)

    bench = sub.add_parser("bench", help="time the scripted grasp; write figures as JSON",
                           description="Times the scripted grasp with every system of the "
                                       "diagram in place, against the plant alone replaying "
                                       "the same commands.")
    bench.add_argument("--json", default=None, help="write the figures here")
    bench.add_argument("--objects", default="box,mug,banana")
    bench.add_argument("--runs", type=int, default=5)
    bench.add_argument("--config", default=None)
    bench.set_defaults(run=_bench)

    train = sub.add_parser("train", help="train a policy from a YAML config",
                           description="Value iteration from the initiation set, then SARSA "
                                       "episodes; writes DIR/policy.npz (also the checkpoint), "
                                       "DIR/episodes.jsonl and DIR/config.yaml.")
    train.add_argument("--config", default=None, help="a YAML file over the defaults")
    train.add_argument("--out", default=None, help="the run's folder")
    train.add_argument("--resume", default=None, metavar="DIR",
                       help="go on from the last checkpoint of the run in DIR")
    train.add_argument("--episodes", type=int, default=None, help="override learner.episodes")
    train.add_argument("--workers", type=int, default=None, help="override learner.workers")
    train.set_defaults(run=_train)

    evaluation = sub.add_parser(
        "eval", help="success rates of a policy over seeded trials",
        description="Each trial draws the palm's start (±3 cm across, ±2 cm in height), the "
                    "object's yaw over the whole circle, its mass (x0.7 to x1.5) and the "
                    "hand-object friction (0.5 to 1.0) (ranges: the config's evaluation "
                    "section); the policy runs its episode; then the palm lifts and the object "
                    "is pushed along ±x, ±y, ±z (10 m/s² x its mass).")
    evaluation.add_argument("--policy", required=True,
                            help="a policy file (.npz from grasp train), or scripted, random, "
                                 "rules (the config's strategy rules alone, untrained)")
    evaluation.add_argument("--object", default="box",
                            help="a shipped object (box, mug, banana) or an SDF path")
    evaluation.add_argument("--trials", type=int, default=20)
    evaluation.add_argument("--seed", type=int, default=0)
    evaluation.add_argument("--json", default=None, help="write the results here")
    evaluation.add_argument("--condition", choices=CONDITIONS, default="static",
                            help="static: the object at rest on the table; moving: it starts "
                                 "8 cm away and slides toward the hand at 0.1-0.3 m/s")
    evaluation.add_argument("--workers", type=int, default=None,
                            help="processes (default: the config's, 0 = one per core)")
    evaluation.add_argument("--config", default=None)
    evaluation.set_defaults(run=_eval)

    demo = sub.add_parser(
        "demo", help="the main job on built-in defaults",
        description="Trains on the box from the initiation set with the strategy rules and "
                    "without them, freezes both policies, evaluates them beside the rules "
                    "alone and the scripted and random baselines on box, mug and banana "
                    "(static and moving) on the same draws, records a trial on each object and "
                    "writes DIR/index.html, DIR/policy.npz, DIR/policy_alone.npz and the "
                    "results under DIR.")
    demo.add_argument("--out", default="reports/demo",
                      help="the run's folder (default: %(default)s)")
    demo.add_argument("--quick", action="store_true",
                      help="the same steps with short training and a few trials, for a first "
                           "look (under two minutes on 2 cores; the page says so)")
    demo.add_argument("--config", default=None,
                      help="YAML over the committed defaults (sections learner, demo, ...)")
    demo.set_defaults(run=_demo)

    report = sub.add_parser("report", help="rebuild the HTML report of a run directory",
                            description="Rebuilds RUN_DIR/index.html from the files grasp "
                                        "demo wrote there (summary.json, episodes.jsonl, "
                                        "config.yaml, the recordings).")
    report.add_argument("run_dir")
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


if __name__ == "__main__":
    sys.exit(main())
