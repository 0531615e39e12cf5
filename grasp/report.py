"""The HTML report of a run directory (`grasp demo` writes one; `grasp report DIR` rebuilds it).

For a demo run it reads only files in DIR: `summary.json` (the evaluations, timings,
recordings and the quality trace the demo measured), the training logs (`episodes*.jsonl`,
`validation*.jsonl`) and `config.yaml`, and writes `index.html` with its SVG images beside it.
The page embeds the meshcat recordings (`<object>.html`, each self-contained) in frames and
loads no script from anywhere else, so it opens offline. For a folder `grasp train` wrote (no
`summary.json`), the page shows that run's learning curves, how its episodes ended, and its
validation success.
"""

import html
import json
from pathlib import Path

import numpy as np

from grasp.atomic import write_atomically

# The paper's figures (2.6 GHz quad-core): SPEC "Results to reproduce and beat".
PAPER = {"episode_wall_s": "2 (typical)", "steps_per_s": "120–500, 250 on average",
         "policy_query_ms": "2.9 at about 10,000 states", "quality_ms": "21.4"}


class ReportError(ValueError):
    """A run directory that lacks what the report is built from."""


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReportError(f"{path}: missing; {path.parent} is neither a grasp demo run "
                          "(summary.json) nor a grasp train run (episodes.jsonl)") from None
    except json.JSONDecodeError as e:
        raise ReportError(f"{path}: not valid JSON ({e})") from None


def read_episodes(path: Path) -> list:
    if not path.exists():
        return []
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a line cut short; the log is valid up to it
    return rows


# --- images -------------------------------------------------------------------------------
def _tick(value) -> str:
    return f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.3g}"


def svg_plot(series, x_label, y_label, title, width=640, height=300, y_range=None,
             markers=False):
    """A line plot as SVG text. series: [(label, xs, ys, colour)]. With `y_range` (low, high)
    every series shares the left axis; without, the first is on the left axis and a second
    (if any) is scaled to its own range and labelled on the right. With `markers`, each point
    is also drawn as a dot (a series of one point shows)."""
    own_axes = y_range is None
    legend_rows = (len(series) + 3) // 4  # four labels a row, beneath the plot
    left, top, bottom = 60, 30, 45 + 16 * legend_rows
    right = 60 if own_axes and len(series) > 1 else 20
    w, h = width - left - right, height - top - bottom
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
             f'font-family="sans-serif" font-size="12">',
             f'<rect width="{width}" height="{height}" fill="white"/>',
             f'<text x="{width / 2}" y="18" text-anchor="middle" font-size="14">'
             f'{html.escape(title)}</text>',
             f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#888"/>']
    all_x = [x for _, xs, _, _ in series for x in xs]
    x0, x1 = (min(all_x), max(all_x)) if all_x else (0.0, 1.0)
    x1 = x1 if x1 > x0 else x0 + 1.0
    for k, (label, xs, ys, colour) in enumerate(series):
        if own_axes:
            finite = [y for y in ys if y is not None]
            y0, y1 = (min(finite), max(finite)) if finite else (0.0, 1.0)
            if y1 <= y0:
                y0, y1 = y0 - 0.5, y1 + 0.5
        else:
            y0, y1 = y_range
        xy = [(left + w * (x - x0) / (x1 - x0), top + h * (1 - (y - y0) / (y1 - y0)))
              for x, y in zip(xs, ys) if y is not None]
        points = " ".join(f"{px:.1f},{py:.1f}" for px, py in xy)
        parts.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.8" '
                     f'points="{points}"/>')
        if markers:
            parts.extend(f'<circle cx="{px:.1f}" cy="{py:.1f}" r="3" fill="{colour}"/>'
                         for px, py in xy)
        if own_axes or k == 0:
            axis_x, anchor = (left - 6, "end") if k == 0 else (left + w + 6, "start")
            tint = colour if own_axes else "black"
            for frac in (0.0, 0.5, 1.0):
                value = y0 + frac * (y1 - y0)
                parts.append(f'<text x="{axis_x}" y="{top + h * (1 - frac) + 4:.1f}" '
                             f'text-anchor="{anchor}" fill="{tint}">{_tick(value)}</text>')
        parts.append(f'<text x="{left + 150 * (k % 4)}" y="{top + h + 54 + 16 * (k // 4)}" '
                     f'fill="{colour}">{html.escape(label)}</text>')
    for frac in (0.0, 0.5, 1.0):
        value = x0 + frac * (x1 - x0)
        parts.append(f'<text x="{left + w * frac:.1f}" y="{top + h + 16}" '
                     f'text-anchor="middle">{_tick(value)}</text>')
    parts.append(f'<text x="{left + w / 2}" y="{top + h + 34}" text-anchor="middle">'
                 f'{html.escape(x_label)}</text>')
    parts.append(f'<text x="14" y="{top + h / 2}" text-anchor="middle" '
                 f'transform="rotate(-90 14 {top + h / 2})">{html.escape(y_label)}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def trailing_means(values, window):
    """At each index, the mean of the last `window` values up to it (fewer at the start)."""
    return [float(np.mean(values[max(0, k + 1 - window):k + 1])) for k in range(len(values))]


RUN_COLOURS = {"learned": ("#1f77b4", "#9ecae1"), "learned-alone": ("#d62728", "#fc9272")}


def learning_curve_svg(runs, window=20, object_name="box"):
    """The share of training episodes that ended in a grasp, over the last `window`, for each
    run ({name: rows of episodes.jsonl})."""
    series = []
    for name, episodes in runs.items():
        grasped = [bool(e["grasped"]) for e in episodes]
        shares = trailing_means(grasped, window)
        series.append((name, [e["episode"] for e in episodes], shares,
                       RUN_COLOURS.get(name, ("#333333",))[0]))
    return svg_plot(series, "training episode",
                    f"share of the last {window} that grasped",
                    f"Training episodes ending in a grasp, on the {object_name}",
                    y_range=(0.0, 1.0))


def return_curve_svg(episodes, window=20):
    """Each training episode's return, and its mean over the last `window`."""
    returns = [e["return"] for e in episodes]
    means = trailing_means(returns, window)
    xs = [e["episode"] for e in episodes]
    low, high = (min(returns), max(returns)) if returns else (0.0, 1.0)
    return svg_plot([("return", xs, returns, "#9ecae1"),
                     (f"mean of the last {window}", xs, means, "#1f77b4")],
                    "training episode", "return (undiscounted)", "Training episode returns",
                    y_range=(low, high if high > low else low + 1.0))


def decisions_per_s(episodes):
    """Decisions per second of training, per process: decisions over the episodes' own wall
    time (the total across processes is this times the workers)."""
    wall = sum(e["wall_s"] for e in episodes)
    return sum(e["length"] for e in episodes) / wall if wall > 0 else 0.0


def validation_svgs(curves):
    """Two plots of the validation set's success: against training episodes, and against
    training wall time. curves: {policy name: rows of validation.jsonl}."""
    plots = []
    for x_key, x_label in (("episodes", "training episodes"),
                           ("training_wall_s", "training wall time (s)")):
        series = []
        for name, rows in curves.items():
            dark, light = RUN_COLOURS.get(name, ("#333333", "#999999"))
            xs = [r[x_key] for r in rows]
            series.append((f"{name} lift", xs, [r["lift_success_rate"] for r in rows], dark))
            series.append((f"{name} shake", xs, [r["shake_success_rate"] for r in rows], light))
        plots.append(svg_plot(series, x_label, "success on the validation set",
                              f"Validation success against {x_label}", y_range=(0.0, 1.0)))
    return plots


def quality_svg(trace):
    return svg_plot([("epsilon", trace["times_s"], trace["epsilon"], "#2ca02c")],
                    "time in the episode (s)", "Ferrari–Canny epsilon",
                    f"Grasp quality over an episode ({trace['object']}, learned policy)")


# --- the page -----------------------------------------------------------------------------
def _percent(rate, interval):
    return (f"{100 * rate:.0f}% <span class='ci'>({100 * interval[0]:.0f}–"
            f"{100 * interval[1]:.0f})</span>")


def target_verdicts(evaluation, target):
    """[(lift or shake, the target rate, met)] of one evaluation against its target."""
    return [(key, target[key], evaluation[f"{key}_success_rate"] >= target[key])
            for key in ("lift", "shake") if target and target.get(key) is not None]


def _marked(text, met):
    return f"<span class='{'met' if met else 'missed'}'>{text}</span>"


def _results_table(evaluations, targets):
    rows = []
    for e in evaluations:
        target = targets.get(e["policy"], {}).get(f"{e['object']}/{e['condition']}")
        parts = [_marked(f"{key} ≥ {100 * rate:.0f}%: {'met' if ok else 'MISSED'}", ok)
                 for key, rate, ok in target_verdicts(e, target)]
        verdict = f"<td>{'; '.join(parts)}</td>"
        failed = f" ({e['failed_simulations']} failed)" if e.get("failed_simulations") else ""
        rows.append(f"<tr><td>{html.escape(e['object'])}</td><td>{e['condition']}</td>"
                    f"<td>{html.escape(e['policy'])}</td><td>{e['trials']}{failed}</td>"
                    f"<td>{_percent(e['lift_success_rate'], e['lift_ci95'])}</td>"
                    f"<td>{_percent(e['shake_success_rate'], e['shake_ci95'])}</td>"
                    f"<td>{_standard_shake(e)}</td>{verdict}</tr>")
    return ("<table><tr><th>object</th><th>condition</th><th>policy</th><th>trials</th>"
            "<th>lift success (95% interval)</th><th>shake success (95% interval)</th>"
            "<th title='the field&#39;s standard test: gravity off, 10 m/s² × mass along each "
            "axis for 2 s from the lifted grasp; under 5 cm and 15°'>standard shake "
            "(95% interval)</th><th>target</th></tr>\n" + "\n".join(rows) + "\n</table>")


def _standard_shake(evaluation):
    """The standard test's rate, or a dash where it was not run (the moving condition, a
    policy not in demo.standard_test_policies)."""
    rate = evaluation.get("standard_shake_success_rate")
    return "–" if rate is None else _percent(rate, evaluation["standard_shake_ci95"])


# The test set's targets (README, "The test set and the new starts"): lift on every object
# and on average, shake on average, and the deepest penetration.
TEST_SET_TARGETS = {"lift_each": 0.7, "lift_mean": 0.9, "shake_mean": 0.8,
                    "penetration_m": 0.002}


def _test_set_table(rows):
    """The test set: per object, the learned and the scripted policy side by side, the learned
    policy's figures marked against the targets, and why its failed trials failed."""
    from grasp.evaluation import failures_text  # it imports Drake, which only this part needs

    by_object = {}
    for r in rows:
        by_object.setdefault(r["object"], {})[r["policy"]] = r
    policies = ("learned", "scripted")
    t = TEST_SET_TARGETS
    lines = []
    for name, results in by_object.items():
        cells = []
        for p in policies:
            if p not in results:
                cells.append("<td>-</td><td>-</td>")
                continue
            lift = _percent(results[p]["lift_success_rate"], results[p]["lift_ci95"])
            if p == "learned":
                lift = _marked(lift, results[p]["lift_success_rate"] >= t["lift_each"])
            cells.append(f"<td>{lift}</td><td>"
                         f"{_percent(results[p]['shake_success_rate'], results[p]['shake_ci95'])}"
                         "</td>")
        deepest = max(r.get("deepest_penetration_m", 0.0) for r in results.values())
        trials = max(r["trials"] for r in results.values())
        learned = results.get("learned", {})
        why = html.escape(failures_text(learned)) if "failures" in learned else "-"
        lines.append(f"<tr><td>{html.escape(name)}</td><td>{trials}</td>{''.join(cells)}"
                     f"<td>{_marked(f'{1000 * deepest:.1f}', deepest <= t['penetration_m'])}"
                     f"</td><td>{why}</td></tr>")
    means = []
    for p in policies:
        chosen = [r for r in rows if r["policy"] == p]
        for key in ("lift", "shake"):
            if not chosen:
                means.append("<td>-</td>")
                continue
            mean = np.mean([r[f"{key}_success_rate"] for r in chosen])
            text = f"{mean:.0%}"
            if p == "learned":
                text = _marked(text, mean >= t[f"{key}_mean"])
            means.append(f"<td>{text}</td>")
    lines.append(f"<tr><td><b>mean</b></td><td></td>{''.join(means)}<td></td><td></td></tr>")
    return ("<table><tr><th>object</th><th>trials</th><th>learned lift</th>"
            "<th>learned shake</th><th>scripted lift</th><th>scripted shake</th>"
            "<th>deepest penetration (mm)</th><th>why the learned policy's failed trials "
            "failed</th></tr>\n" + "\n".join(lines) + "\n</table>")


def _comparisons_table(comparisons):
    rows = []
    for c in comparisons:
        cells = c["cells"] + [dict(c["pooled"], object="all pooled", condition="")]
        for r in cells:
            # Told apart at the 5% level: green where the first policy wins, red where it loses.
            strong = r["p_value"] < 0.05
            tone = " class=met" if r["won"] > r["lost"] else " class=missed"
            rows.append(f"<tr><td>{html.escape(c['first'])} vs {html.escape(c['second'])}</td>"
                        f"<td>{c['key']}</td><td>{html.escape(r['object'])}</td>"
                        f"<td>{r['condition']}</td><td>{r['trials']}</td><td>{r['won']}</td>"
                        f"<td>{r['lost']}</td><td{tone if strong else ''}>"
                        f"{r['p_value']:.3g}</td></tr>")
    return ("<table><tr><th>pair</th><th>success</th><th>object</th><th>condition</th>"
            "<th>draws</th><th>won</th><th>lost</th><th>sign test p</th></tr>\n"
            + "\n".join(rows) + "\n</table>")


def _machine_text(timing):
    """The machine and the process environment a run's timings were measured in (a run from
    before the environment was recorded: the machine alone)."""
    environment = timing.get("environment")
    if not environment:
        return timing.get("machine", "")
    settings = ", ".join(f"{k}={'unset' if v is None else v or repr(v)}"
                         for k, v in environment.items())  # set empty: ''
    return f"{timing.get('machine', '')}; process environment {settings}"


def _timing_table(timing):
    rows = [("episode wall time (s), training, mean", f"{timing['episode_wall_s']:.2f}",
             PAPER["episode_wall_s"]),
            ("decisions per second in training, per process",
             f"{timing.get('decisions_per_s', 0.0):.1f}", "-"),
            ("decisions per second in training, all processes",
             f"{timing.get('decisions_per_s_total', 0.0):.1f}", "-"),
            (f"plant steps per second ({timing.get('time_step_ms', 1):g} ms step, every system "
             "in place, a recorded trial)", f"{timing['steps_per_s']:.0f}", PAPER["steps_per_s"]),
            (f"policy query (ms) at {timing['policy_states']} states",
             f"{timing['policy_query_ms']:.3f}", PAPER["policy_query_ms"]),
            ("grasp quality of a held grasp (ms)", f"{timing['quality_ms']:.2f}",
             PAPER["quality_ms"]),
            ("training wall time (s), with the rules", f"{timing['training_s']:.0f}", "-"),
            ("training wall time (s), learned alone",
             f"{timing.get('training_alone_s', 0.0):.0f}", "-"),
            ("evaluation wall time (s)", f"{timing['evaluation_s']:.0f}", "-"),
            ("the whole demo (s)", f"{timing.get('demo_s', 0.0):.0f}", "-")]
    return ("<table><tr><th>figure</th><th>this run</th><th>the paper</th></tr>\n"
            + "\n".join(f"<tr><td>{a}</td><td>{b}</td><td>{c}</td></tr>" for a, b, c in rows)
            + "\n</table>")


def _test_set_section(rows):
    if not rows:
        return ""
    return ("<h2>The test set: objects never trained on</h2><p>The project's test objects "
            "(models/test_set), loaded as a user's SDF files are: the frozen learned policy and "
            "the scripted baseline, at rest, on the same draws (Wilson 95% intervals). "
            "Targets (marked on the learned policy's lifts and means, and on the deepest "
            "penetration of either policy): lift at least 90% on average "
            "and 70% on every object, shake at least 80% on average, at or above the scripted "
            "baseline, penetration at most 2 mm. Why a trial failed is read from its record "
            "(grasp.evaluation.failure): no finger on the object or no force closure at the "
            "episode's end, not held after the lift, or in the pushes turned more than 15°, slid "
            "more than 2 cm or let go.</p>"
            + _test_set_table(rows))


def _ranges_text(ranges):
    return ", ".join(f"{html.escape(k)} = {html.escape(json.dumps(v))}"
                     for k, v in ranges.items())


def write_report(run_dir) -> Path:
    """Builds DIR/index.html (and its SVG images) from the files in DIR: a demo run's page,
    or, for a folder `grasp train` wrote, the page of its training."""
    run = Path(run_dir)
    if not run.is_dir():
        raise ReportError(f"{run}: no such run directory")
    if not (run / "summary.json").exists() and (run / "episodes.jsonl").exists():
        return _write_training_report(run)
    try:
        return _write_report(run)
    except (KeyError, TypeError) as e:
        raise ReportError(f"{run / 'summary.json'}: not the summary grasp demo "
                          f"writes (missing or malformed field {e})") from None


PAGE_STYLE = """<style>body{font-family:sans-serif;margin:2em;max-width:1000px}
td,th{padding:3px 9px;text-align:left;border-bottom:1px solid #ddd}
.ci{color:#666;font-size:90%} .met{color:#176b1c} .missed{color:#b00020;font-weight:bold}
iframe{border:1px solid #ccc} pre{background:#f6f6f6;padding:1em;overflow:auto}</style>"""


def _config_text(run: Path) -> str:
    path = run / "config.yaml"
    return path.read_text(encoding="utf-8") if path.exists() else "(config.yaml missing)"


def _config_section(run: Path) -> str:
    return f"<h2>Config used</h2>\n<pre>{html.escape(_config_text(run))}</pre>"


def _write_training_report(run: Path) -> Path:
    """The page of a `grasp train` run: its learning curves, how its episodes ended, and its
    validation success when it validated."""
    import yaml

    episodes = read_episodes(run / "episodes.jsonl")
    if not episodes:
        raise ReportError(f"{run / 'episodes.jsonl'}: no episode logged yet")
    try:
        scene = (yaml.safe_load(_config_text(run)) or {}).get("scene", {})
        object_name = str(scene.get("object", "box")) if isinstance(scene, dict) else "box"
    except yaml.YAMLError:
        object_name = "(unreadable config.yaml)"
    try:
        images = [("learning_curve.svg", learning_curve_svg({"learned": episodes},
                                                            object_name=object_name)),
                  ("returns.svg", return_curve_svg(episodes))]
        validation = read_episodes(run / "validation.jsonl")
        if validation:
            images += zip(("validation_episodes.svg", "validation_time.svg"),
                          validation_svgs({"learned": validation}))
        ends = {}
        for e in episodes:
            ends[e["end"]] = ends.get(e["end"], 0) + 1
        grasped = sum(bool(e["grasped"]) for e in episodes)
        rows = [("episodes logged", f"{len(episodes)} (last: {episodes[-1]['episode']})"),
                ("ended in a grasp", f"{grasped} ({grasped / len(episodes):.0%})"),
                ("how they ended", ", ".join(f"{k} {v}" for k, v in sorted(ends.items()))),
                ("states stored", f"{episodes[-1]['states_stored']}"),
                ("episodes' own wall time (s)", f"{sum(e['wall_s'] for e in episodes):.1f}"),
                ("decisions per second, per process", f"{decisions_per_s(episodes):.1f}")]
        if validation:
            last = validation[-1]
            rows.append((f"validation after {last['episodes']} episodes "
                         f"({last['trials']} trials, seed {last['seed']})",
                         f"lift {last['lift_success_rate']:.0%}, shake "
                         f"{last['shake_success_rate']:.0%}"))
    except (KeyError, TypeError) as e:
        raise ReportError(f"{run / 'episodes.jsonl'}: not the log grasp train writes "
                          f"(missing or malformed field {e})") from None
    for name, svg in images:
        write_atomically(run / name, svg)
    table = "\n".join(f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td></tr>"
                      for a, b in rows)
    pictures = "".join(f'<p><img src="{name}" alt="{name[:-4].replace("_", " ")}"></p>'
                       for name, _ in images)
    page = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>grasp: training on the {html.escape(object_name)}
</title>{PAGE_STYLE}</head><body>
<h1>Training on the {html.escape(object_name)}</h1>
<p>A run of <code>grasp train</code>, from the files in its folder: the log of its episodes,
its config and, when it validated, the frozen greedy policy's success on the validation set
at every checkpoint. <code>grasp eval --policy policy.npz</code> measures the policy itself.</p>
<table>{table}</table>
{pictures}
{_config_section(run)}
</body></html>
"""
    path = run / "index.html"
    write_atomically(path, page)
    return path


# The demo's two training runs: their file names in the run folder.
RUNS = {"learned": ("episodes.jsonl", "validation.jsonl"),
        "learned-alone": ("episodes_alone.jsonl", "validation_alone.jsonl")}


# --- the optional section: deep RL and other training runs beside the demo's learners -------
SB3_FOLDER = "sb3"  # DIR/sb3/<name>/: a grasp train-sb3 run, judged into DIR/sb3/<name>/eval
TRAIN_FOLDER = "train"  # DIR/train/<name>/: a grasp train run, judged into .../<name>/eval
SB3_COLOURS = ("#2ca02c", "#9467bd", "#8c564b", "#e377c2")
TRAIN_COLOURS = ("#17becf", "#bcbd22", "#7f7f7f", "#ff7f0e")
LIFT_TARGET = 0.8  # the comparison asks how many decisions each learner needs to lift this


def read_monitor(path: Path) -> list:
    """The episodes of an SB3 monitor.csv (after its '#' line): return r, length l, wall t
    since the start, and how each ended."""
    import csv

    lines = path.read_text(encoding="utf-8").splitlines()
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    return [{"r": float(r["r"]), "l": int(r["l"]), "t": float(r["t"]), "end": r.get("end", "")}
            for r in rows]


def grasp_share_by_decisions(lengths, grasped, window=50):
    """(decisions simulated by the end of each episode, the share of the last `window`
    episodes that ended in a grasp)."""
    return np.cumsum(lengths).tolist(), trailing_means([bool(g) for g in grasped], window)


def validation_by_decisions(episodes, validation):
    """(decisions simulated by each validation check, its lift rate): a check after E
    episodes comes after the decisions of episodes 0 to E - 1."""
    lengths = [e["length"] for e in sorted(episodes, key=lambda e: e["episode"])]
    done = np.concatenate([[0], np.cumsum(lengths)])
    checks = [r for r in validation if r["episodes"] < len(done)]
    return ([int(done[r["episodes"]]) for r in checks],
            [r["lift_success_rate"] for r in checks])


def first_reaching(decisions, rates, target=LIFT_TARGET):
    """The fewest decisions after which the rate reached `target` (None: never)."""
    return next((d for d, r in sorted(zip(decisions, rates)) if r >= target - 1e-9), None)


SB3_FIELDS = ("algo", "environments", "steps", "training_wall_s")  # what the section reads
EVAL_KEYS = {"object", "lift_success_rate", "shake_success_rate"}


def _judged(path: Path):
    """DIR/.../summary.json of grasp eval --objects (None where not judged yet)."""
    if not path.exists():
        return None
    judged = _read_json(path)
    if not (isinstance(judged, list) and all(isinstance(r, dict) and EVAL_KEYS <= set(r)
                                             for r in judged)):
        raise ReportError(f"{path}: not the summary.json grasp eval --objects writes (a list "
                          "of results by object)")
    return {r["object"]: r for r in judged}


def judged_snapshots(folder: Path) -> list:
    """[(steps, results by object)] of the snapshots judged into
    snapshots/model_<steps>_steps/summary.json (grasp eval --objects ... --out that folder)."""
    found = []
    for path in (folder / "snapshots").glob("model_*_steps/summary.json"):
        steps = path.parent.name[len("model_"):-len("_steps")]
        if steps.isdigit():
            found.append((int(steps), _judged(path)))
    return sorted(found)


def deep_rl_runs(run: Path) -> list:
    """[(name, sb3.json, episodes, eval results by object or None, judged snapshots)] of
    DIR/sb3/*, by name."""
    found = []
    for info_path in sorted((run / SB3_FOLDER).glob("*/sb3.json")):
        folder = info_path.parent
        info = _read_json(info_path)
        missing = [k for k in SB3_FIELDS if not isinstance(info, dict) or k not in info]
        if missing:
            raise ReportError(f"{info_path}: not the sb3.json grasp train-sb3 writes "
                              f"(missing {', '.join(missing)})")
        found.append((folder.name, info,
                      read_monitor(folder / "monitor.csv") if (folder / "monitor.csv").exists()
                      else [], _judged(folder / "eval" / "summary.json"),
                      judged_snapshots(folder)))
    return found


def training_runs(run: Path) -> list:
    """[(name, episodes, validation, training wall s, with rules, eval results or None)] of
    DIR/train/*: folders grasp train wrote (episodes.jsonl beside policy.npz), by name."""
    from grasp.config import ConfigError, config_from_yaml
    from grasp.training import checkpoint_progress

    found = []
    for log in sorted((run / TRAIN_FOLDER).glob("*/episodes.jsonl")):
        folder, config_path = log.parent, log.parent / "config.yaml"
        if not config_path.exists():
            raise ReportError(f"{config_path}: missing (grasp train writes it beside "
                              "episodes.jsonl)")
        try:
            config = config_from_yaml(config_path.read_text(encoding="utf-8"))
        except (ConfigError, RuntimeError, ValueError) as e:
            raise ReportError(f"{config_path}: not the config grasp train writes ({e})") \
                from None
        progress = checkpoint_progress(folder)
        found.append((folder.name, read_episodes(log),
                      read_episodes(folder / "validation.jsonl"),
                      progress.wall_s if progress else None, bool(config.learner.strategies),
                      _judged(folder / "eval" / "summary.json")))
    return found


def _cells(results):
    return "".join(
        f"<td>{100 * r['lift_success_rate']:.0f}% / {100 * r['shake_success_rate']:.0f}%"
        f"</td>" if r else "<td>–</td>" for r in results)


def _reached(decisions) -> str:
    return f"<td>{decisions:,}</td>" if decisions is not None else "<td>not reached</td>"


def _beside_learner_section(run: Path, summary, logs) -> str:
    """Where DIR/sb3 holds deep-RL runs or DIR/train other training runs: set beside the
    demo's learners, by simulated decisions and training wall time, judged on the same
    draws, and the lift where each trained against the decisions simulated."""
    runs, trained = deep_rl_runs(run), training_runs(run)
    if not runs and not trained:
        return ""
    static = {(e["policy"], e["object"]): e for e in summary["evaluations"]
              if e["condition"] == "static"}
    objects = list(dict.fromkeys(e["object"] for e in summary["evaluations"]))
    wall = {"learned": summary["timing"].get("training_s"),
            "learned-alone": summary["timing"].get("training_alone_s")}
    rows, shares, lifts = [], [], []

    def add_learner(name, label, episodes, validation, wall_s, results, colour):
        """A row of the table (label) and the plots' lines (name: the legend is short)."""
        xs, ys = validation_by_decisions(episodes, validation)
        rows.append(f"<tr><td>{html.escape(label)}</td>"
                    f"<td>{sum(e['length'] for e in episodes):,}</td>"
                    f"<td>{'–' if wall_s is None else f'{wall_s:,.0f}'}</td>{_cells(results)}"
                    f"{_reached(first_reaching(xs, ys))}</tr>")
        shares.append((name, *grasp_share_by_decisions(
            [e["length"] for e in episodes], [e["grasped"] for e in episodes]), colour))
        if xs:
            lifts.append((name, xs, ys, colour))

    for name, episodes in logs.items():
        rules = ", with the rules" if name == "learned" else ""
        add_learner(name, f"{name} (the paper's learner{rules})", episodes,
                    read_episodes(run / RUNS[name][1]), wall.get(name),
                    [static.get((name, o)) for o in objects], RUN_COLOURS[name][0])
    for k, (name, episodes, validation, wall_s, rules, judged) in enumerate(trained):
        add_learner(name, f"{name} (grasp train, {len(episodes):,} episodes, "
                    f"{'with the rules' if rules else 'no rules'})", episodes, validation,
                    wall_s, [(judged or {}).get(o) for o in objects],
                    TRAIN_COLOURS[k % len(TRAIN_COLOURS)])
    for k, (name, info, episodes, judged, snapshots) in enumerate(runs):
        colour = SB3_COLOURS[k % len(SB3_COLOURS)]
        trained_on = info.get("object", "box")  # its lift where it trained, as validation's
        points = [(steps, r[trained_on]["lift_success_rate"]) for steps, r in snapshots
                  if trained_on in r]
        if judged and trained_on in judged:
            points.append((info["steps"], judged[trained_on]["lift_success_rate"]))
        points = sorted(dict(points).items())
        rows.append(f"<tr><td>{html.escape(name)} ({html.escape(info['algo'].upper())}, "
                    f"{info['environments']} environments)</td><td>{info['steps']:,}</td>"
                    f"<td>{info['training_wall_s']:,.0f}</td>"
                    f"{_cells([(judged or {}).get(o) for o in objects])}"
                    f"{_reached(first_reaching(*zip(*points)) if points else None)}</tr>")
        if points:
            lifts.append((name, [p[0] for p in points], [p[1] for p in points], colour))
        if episodes and all(e["end"] for e in episodes):  # older runs did not log the end
            shares.append((name, *grasp_share_by_decisions(
                [e["l"] for e in episodes], [e["end"] == "grasp" for e in episodes]), colour))
    write_atomically(run / "deep_rl.svg", svg_plot(
        shares, "simulated decisions", "share of the last 50 that grasped",
        "Training episodes ending in a grasp, by decisions simulated", y_range=(0.0, 1.0)))
    most = max((x for _, xs, _, _ in lifts for x in xs), default=1)
    target = (f"{100 * LIFT_TARGET:.0f}%", [0, most], [LIFT_TARGET] * 2, "#bbbbbb")
    write_atomically(run / "lift_by_decisions.svg", svg_plot(
        [target, *lifts], "simulated decisions", "lift success",
        "Lift where each trained (the box in the demo), by decisions simulated",
        y_range=(0.0, 1.0), markers=True))
    head = "".join(f"<th>{html.escape(o)} lift / shake</th>" for o in objects)
    return f"""<h2>Against deep RL and other training runs</h2>
<p>Deep-RL baselines trained with <code>grasp train-sb3</code> into {SB3_FOLDER}/&lt;name&gt;,
and other runs of the paper's learner trained with <code>grasp train</code> into
{TRAIN_FOLDER}/&lt;name&gt;, each judged with <code>grasp eval --objects ... --out
&lt;its folder&gt;/eval</code>; to compare on the same draws, judge them with this demo's
trials and seed. Decisions are the training episodes' (the learner's value iteration and
validation are not counted); wall times are training's, measured where each ran. The last
column is the fewest decisions after which lift on the object a run trained on (the box in
the demo) reached {100 * LIFT_TARGET:.0f}%: for the
paper's learner on its validation draws at each checkpoint, for deep RL on the snapshots judged
into {SB3_FOLDER}/&lt;name&gt;/snapshots/model_&lt;steps&gt;_steps/ and the final model.</p>
<table><tr><th>policy</th><th>simulated decisions</th><th>training wall s</th>{head}
<th>lift {100 * LIFT_TARGET:.0f}% where trained, first after</th></tr>
{"".join(rows)}
</table>
<p><img src="lift_by_decisions.svg" alt="lift against decisions simulated"></p>
<p><img src="deep_rl.svg" alt="training episodes ending in a grasp, by decisions"></p>"""


def _write_report(run: Path) -> Path:
    summary = _read_json(run / "summary.json")
    logs = {name: read_episodes(run / log) for name, (log, _) in RUNS.items()}
    write_atomically(run / "learning_curve.svg",
                     learning_curve_svg({k: v for k, v in logs.items() if v}))
    curves = {name: read_episodes(run / validation) for name, (_, validation) in RUNS.items()}
    curves = {k: v for k, v in curves.items() if v}
    images = ['<p><img src="learning_curve.svg" alt="training episodes ending in a grasp"></p>']
    if curves:
        for name, svg in zip(("validation_episodes.svg", "validation_time.svg"),
                             validation_svgs(curves)):
            write_atomically(run / name, svg)
            images.append(f'<p><img src="{name}" alt="validation success"></p>')
    write_atomically(run / "quality.svg", quality_svg(summary["quality_trace"]))
    images.append('<p><img src="quality.svg" alt="grasp quality over an episode"></p>')
    evaluations = summary["evaluations"]
    ranges = {}
    for e in evaluations:
        ranges.update(e["ranges"])
    frames = "\n".join(
        f"<h3>{html.escape(r['object'])} ({r['condition']}, trial {r['trial']}: lift "
        f"{'ok' if r['lift_success'] else 'no'}, shake {'ok' if r['shake_success'] else 'no'})"
        f"</h3><p><a href='{html.escape(r['file'])}'>{html.escape(r['file'])}</a> (opens on "
        "its own too)</p>"
        f"<iframe src='{html.escape(r['file'])}' width='860' height='520'></iframe>"
        for r in summary["recordings"])
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in summary.get("notes", []))
    quick = ("<p class='missed'>A quick run (grasp demo --quick): 8 training episodes per run, "
             "one trial per policy and object (three of the test set), at rest only, at "
             "training's plant step; a first "
             "look at every step, whose figures are not results.</p>"
             if summary.get("quick") else "")
    comparisons = summary.get("comparisons", [])
    page = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>grasp: trained on the box, tried on the unseen</title>
{PAGE_STYLE}
</head><body>
{quick}
<h1>Trained on the box, tried on the unseen mug and banana</h1>
<p>{html.escape(summary['headline'])}</p>
<h2>Success</h2>
<p>Each trial draws: {_ranges_text(ranges)}. After the policy's episode the hand keeps its last
finger targets and the palm lifts for 1 s: <b>lift success</b> means the object is then at
least 3 cm clear of the table, held by the thumb and another digit. <b>Shake success</b> means
it then stays within 2 cm and 15° of its pose in the palm, thumb and another digit on it,
through pushes of 10 m/s² × its mass along +x, −x, +y, −y, +z, −z (0.5 s each). <b>Standard
shake</b> is the field's standard test (DexGraspBench's): from the same lifted grasp, gravity
off, the same push along each axis as six separate 2 s trials; under 5 cm and 15° in all six
(run at rest only). Intervals are
Wilson 95% intervals. Policies, all on the same draws: <i>learned</i> is the frozen greedy
policy trained on the box with the strategy rules; <i>learned-alone</i> training with no rules
at all (the paper's learner alone, deciding as often as the line above says and approaching
at its own speed, <code>demo.alone_approach_speed_m_per_s</code>, and judged so); <i>rules</i> the strategy rules alone, untrained;
<i>scripted</i> approaches the object (it knows where it is), closes and holds, never turning
the wrist; <i>random</i> picks a basis action uniformly at every decision.</p>
{_results_table(evaluations, summary.get('targets', {}))}
{_test_set_section(summary.get('test_set', []))}
<ul>{notes}</ul>
<h2>What learning buys: paired draws</h2>
<p>Trial k is the same draw for every policy. A draw is won by the first policy of a pair when
its grasp succeeds and the other's fails, lost the other way round; the p-value is the exact
two-sided sign test (McNemar's) on the won and lost draws.</p>
{_comparisons_table(comparisons) if comparisons else "<p>(no comparisons in this run)</p>"}
{_beside_learner_section(run, summary, {k: v for k, v in logs.items() if v})}
<h2>Recordings</h2>
<p>Meshcat recordings of a trial of the learned policy on each object at rest, and of one
sliding toward the hand: the episode, then the lift and the pushes. Drag to orbit; the
animation controls are in the panel at the right.</p>
{frames}
<h2>Learning</h2>
<p>The validation set is drawn from the evaluation's ranges with a seed of its own (never the
test's), the same draws at every checkpoint; the frozen greedy policy is tried on it at the
start and at every checkpoint of training.</p>
{"".join(images)}
<h2>Timing</h2>
{_timing_table(summary['timing'])}
<p>Measured on this machine ({html.escape(_machine_text(summary['timing']))}).</p>
{_config_section(run)}
</body></html>
"""
    path = run / "index.html"
    write_atomically(path, page)
    return path
