"""The HTML report of a run directory (`grasp demo` writes one; `grasp report DIR` rebuilds it).

It reads only files in DIR: `summary.json` (the evaluations, timings, recordings and the
quality trace the demo measured), `episodes.jsonl` (the training log) and `config.yaml`, and
writes `index.html` with two images beside it, `learning_curve.svg` and `quality.svg`. The page
embeds the meshcat recordings (`<object>.html`, each self-contained) in frames and loads no
script from anywhere else, so it opens offline.
"""

import html
import json
from pathlib import Path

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
        raise ReportError(f"{path}: missing (is this a directory written by grasp demo?)") \
            from None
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
def svg_plot(series, x_label, y_label, title, width=640, height=300):
    """A line plot as SVG text. series: [(label, xs, ys, colour)], the first on the left axis,
    a second (if any) scaled to its own range and labelled on the right."""
    left, right, top, bottom = 60, 60 if len(series) > 1 else 20, 30, 45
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
        finite = [y for y in ys if y is not None]
        y0, y1 = (min(finite), max(finite)) if finite else (0.0, 1.0)
        if y1 <= y0:
            y0, y1 = y0 - 0.5, y1 + 0.5
        points = " ".join(f"{left + w * (x - x0) / (x1 - x0):.1f},"
                          f"{top + h * (1 - (y - y0) / (y1 - y0)):.1f}"
                          for x, y in zip(xs, ys) if y is not None)
        parts.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.8" '
                     f'points="{points}"/>')
        axis_x, anchor = (left - 6, "end") if k == 0 else (left + w + 6, "start")
        for frac in (0.0, 0.5, 1.0):
            value = y0 + frac * (y1 - y0)
            parts.append(f'<text x="{axis_x}" y="{top + h * (1 - frac) + 4:.1f}" '
                         f'text-anchor="{anchor}" fill="{colour}">{value:.3g}</text>')
        parts.append(f'<text x="{left + 8 + 150 * k}" y="{top + 16}" fill="{colour}">'
                     f'{html.escape(label)}</text>')
    for frac in (0.0, 0.5, 1.0):
        value = x0 + frac * (x1 - x0)
        parts.append(f'<text x="{left + w * frac:.1f}" y="{top + h + 16}" '
                     f'text-anchor="middle">{value:.3g}</text>')
    parts.append(f'<text x="{left + w / 2}" y="{height - 8}" text-anchor="middle">'
                 f'{html.escape(x_label)}</text>')
    parts.append(f'<text x="14" y="{top + h / 2}" text-anchor="middle" '
                 f'transform="rotate(-90 14 {top + h / 2})">{html.escape(y_label)}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def learning_curve_svg(episodes):
    xs = [e["episode"] for e in episodes]
    returns = [e["return"] for e in episodes]
    grasps, total = [], 0
    for e in episodes:
        total += bool(e["grasped"])
        grasps.append(total)
    return svg_plot([("return", xs, returns, "#1f77b4"), ("grasps so far", xs, grasps, "#d62728")],
                    "training episode", "return (left), grasps (right)",
                    "Learning curve on the box")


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


def _results_table(evaluations, targets):
    rows = []
    for e in evaluations:
        target = targets.get(f"{e['object']}/{e['condition']}") if e["policy"] == "learned" \
            else None
        parts = [f"<span class='{'met' if ok else 'missed'}'>{key} ≥ {100 * rate:.0f}%: "
                 f"{'met' if ok else 'MISSED'}</span>"
                 for key, rate, ok in target_verdicts(e, target)]
        verdict = f"<td>{'; '.join(parts)}</td>"
        failed = f" ({e['failed_simulations']} failed)" if e.get("failed_simulations") else ""
        rows.append(f"<tr><td>{html.escape(e['object'])}</td><td>{e['condition']}</td>"
                    f"<td>{html.escape(e['policy'])}</td><td>{e['trials']}{failed}</td>"
                    f"<td>{_percent(e['lift_success_rate'], e['lift_ci95'])}</td>"
                    f"<td>{_percent(e['shake_success_rate'], e['shake_ci95'])}</td>{verdict}</tr>")
    return ("<table><tr><th>object</th><th>condition</th><th>policy</th><th>trials</th>"
            "<th>lift success (95% interval)</th><th>shake success (95% interval)</th>"
            "<th>target</th></tr>\n" + "\n".join(rows) + "\n</table>")


def _timing_table(timing):
    rows = [("episode wall time (s), training, mean", f"{timing['episode_wall_s']:.2f}",
             PAPER["episode_wall_s"]),
            ("plant steps per second (1 ms step, every system in place, a recorded trial)",
             f"{timing['steps_per_s']:.0f}", PAPER["steps_per_s"]),
            (f"policy query (ms) at {timing['policy_states']} states",
             f"{timing['policy_query_ms']:.3f}", PAPER["policy_query_ms"]),
            ("grasp quality of a held grasp (ms)", f"{timing['quality_ms']:.2f}",
             PAPER["quality_ms"]),
            ("training wall time (s)", f"{timing['training_s']:.0f}", "-"),
            ("evaluation wall time (s)", f"{timing['evaluation_s']:.0f}", "-")]
    return ("<table><tr><th>figure</th><th>this run</th><th>the paper</th></tr>\n"
            + "\n".join(f"<tr><td>{a}</td><td>{b}</td><td>{c}</td></tr>" for a, b, c in rows)
            + "\n</table>")


def _ranges_text(ranges):
    return ", ".join(f"{html.escape(k)} = {html.escape(json.dumps(v))}"
                     for k, v in ranges.items())


def write_report(run_dir) -> Path:
    """Builds DIR/index.html (and its two SVG images) from the files in DIR."""
    try:
        return _write_report(Path(run_dir))
    except (KeyError, TypeError) as e:
        raise ReportError(f"{Path(run_dir) / 'summary.json'}: not the summary grasp demo "
                          f"writes (missing or malformed field {e})") from None


def _write_report(run: Path) -> Path:
    if not run.is_dir():
        raise ReportError(f"{run}: no such run directory")
    summary = _read_json(run / "summary.json")
    episodes = read_episodes(run / "episodes.jsonl")
    config_text = (run / "config.yaml").read_text(encoding="utf-8") \
        if (run / "config.yaml").exists() else "(config.yaml missing)"
    write_atomically(run / "learning_curve.svg", learning_curve_svg(episodes))
    write_atomically(run / "quality.svg", quality_svg(summary["quality_trace"]))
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
    page = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>grasp: trained on the box, tried on the unseen</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1000px}}
td,th{{padding:3px 9px;text-align:left;border-bottom:1px solid #ddd}}
.ci{{color:#666;font-size:90%}} .met{{color:#176b1c}} .missed{{color:#b00020;font-weight:bold}}
iframe{{border:1px solid #ccc}} pre{{background:#f6f6f6;padding:1em;overflow:auto}}</style>
</head><body>
<h1>Trained on the box, tried on the unseen mug and banana</h1>
<p>{html.escape(summary['headline'])}</p>
<h2>Success</h2>
<p>Each trial draws: {_ranges_text(ranges)}. After the policy's episode the hand keeps its last
finger targets and the palm lifts for 1 s: <b>lift success</b> means the object is then at
least 3 cm clear of the table, held by the thumb and another digit. <b>Shake success</b> means
it then stays within 2 cm and 15° of its pose in the palm, thumb and another digit on it,
through pushes of 10 m/s² × its mass along +x, −x, +y, −y, +z, −z (0.5 s each). Intervals are
Wilson 95% intervals. Policies: <i>learned</i> is the frozen greedy policy trained on the box;
<i>scripted</i> approaches the object (it knows where it is), closes and holds, never turning
the wrist; <i>random</i> picks a basis action uniformly at every decision.</p>
{_results_table(evaluations, summary.get('targets', {}))}
<ul>{notes}</ul>
<h2>Recordings</h2>
<p>Meshcat recordings of a trial of the learned policy on each object at rest, and of one
sliding toward the hand: the episode, then the lift and the pushes. Drag to orbit; the animation controls are in the panel at the right.</p>
{frames}
<h2>Learning</h2>
<p><img src="learning_curve.svg" alt="learning curve"></p>
<p><img src="quality.svg" alt="grasp quality over an episode"></p>
<h2>Timing</h2>
{_timing_table(summary['timing'])}
<p>Measured on this machine ({html.escape(summary['timing'].get('machine', ''))}).</p>
<h2>Config used</h2>
<pre>{html.escape(config_text)}</pre>
</body></html>
"""
    path = run / "index.html"
    write_atomically(path, page)
    return path
