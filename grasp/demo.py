"""`grasp demo`: the scripted grasp on the box, the mug and the banana, recorded and reported.

It writes DIR/<object>.html (a meshcat recording each) and DIR/index.html (what happened to
each object, with the recordings embedded). The learner's training and evaluation join this
job when they exist; until then the demo shows the diagram, its basis actions and the grasp
judge at work.
"""

import html
import time
from pathlib import Path

from grasp.atomic import write_atomically
from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.objects import SHIPPED_OBJECTS, resolve_object
from grasp.recording import make_meshcat, recorder_for
from grasp.simulate import (SCRIPTED_GRASP, describe, held_grasp_summary, parse_action_sequence,
                            run_sequence)


def run_demo(out_dir, config_path=None, objects=SHIPPED_OBJECTS, sequence=SCRIPTED_GRASP,
             out=print):
    out_dir = Path(out_dir)
    steps = parse_action_sequence(sequence)
    rows = []
    for name in objects:
        config = load_config(config_path)
        config.scene.object = name
        source = resolve_object(name)
        meshcat = make_meshcat()
        grasp = make_grasp_diagram(config, source, meshcat=meshcat)
        recorder = recorder_for(grasp)
        start = time.perf_counter()
        result = run_sequence(grasp, steps, recorder=recorder)
        recording = f"{name}.html"
        recorder.stop_and_export(out_dir / recording)
        summary = held_grasp_summary(result)
        out(f"[{name}] {time.perf_counter() - start:.1f} s")
        out(describe(result))
        rows.append((name, recording, summary))
    write_atomically(out_dir / "index.html", _index_html(rows, sequence))
    out(f"wrote {out_dir / 'index.html'}")
    return rows


def _index_html(rows, sequence):
    table = "\n".join(
        f"<tr><td>{html.escape(name)}</td><td>{'held' if s['held'] else 'not held'}</td>"
        f"<td>{100 * s['clearance_m']:.1f}</td><td>{1000 * s['slip_m']:.1f}</td>"
        f"<td>{', '.join(s['digits']) or '-'}</td><td>{1000 * s['max_object_depth_m']:.2f}</td>"
        f"<td>{1000 * s['max_table_depth_m']:.2f}</td>"
        f"<td><a href='{recording}'>{recording}</a></td></tr>"
        for name, recording, s in rows)
    frames = "\n".join(
        f"<h2>{html.escape(name)}</h2><iframe src='{recording}' width='900' height='560'>"
        "</iframe>" for name, recording, _ in rows)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>grasp demo</title>
<style>body{{font-family:sans-serif;margin:2em}}td,th{{padding:4px 10px;text-align:left}}
iframe{{border:1px solid #ccc}}</style></head>
<body><h1>grasp demo: the scripted grasp</h1>
<p>Actions: <code>{html.escape(sequence)}</code>. Held means: during the final hold the object
stays more than 5 cm above the table, touched by the thumb and at least one other digit.</p>
<table><tr><th>object</th><th>result</th><th>lowest clearance in hold (cm)</th>
<th>slip in the palm during hold (mm)</th><th>digits on it through the hold</th>
<th>deepest into object (mm)</th><th>deepest into table (mm)</th><th>recording</th></tr>
{table}
</table>
{frames}
</body></html>
"""
