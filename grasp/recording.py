"""Meshcat recordings exported as self-contained HTML files.

A recording replays transforms only (contact forces do not replay), so it costs almost nothing
while the simulation runs. The HTML file inlines meshcat's JavaScript and needs no network.
"""

import logging

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams

from grasp.atomic import write_atomically


def make_meshcat() -> Meshcat:
    """A meshcat server on localhost only, for recording: nothing needs to connect to it, so
    its "listening for connections" line, which would mislead, is not logged."""
    params = MeshcatParams()
    params.host = "localhost"
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(params)
    finally:
        drake_log.setLevel(level)


CAMERA_DIRECTION = (-0.55, -0.75, 0.45)


def look_at_grasp(meshcat: Meshcat, target_W=(0.0, 0.0, 0.10), distance_m=0.42):
    """Puts the camera where a person sees the hand and the object, not specks mid-frame."""
    target = np.asarray(target_W, dtype=float)
    camera = target + distance_m * np.array(CAMERA_DIRECTION)
    meshcat.SetCameraPose(camera_in_world=camera, target_in_world=target)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)


class Recorder:
    """Starts and stops a meshcat recording of a diagram's MeshcatVisualizer."""

    def __init__(self, meshcat: Meshcat, visualizer):
        self.meshcat = meshcat
        self.visualizer = visualizer

    def start(self):
        self.visualizer.StartRecording(set_transforms_while_recording=False)

    def stop_and_export(self, html_path) -> int:
        """Stops the recording, publishes it and writes the HTML; returns its size in bytes."""
        self.visualizer.StopRecording()
        self.visualizer.PublishRecording()
        html = self.meshcat.StaticHtml()
        write_atomically(html_path, html)
        return len(html.encode("utf-8"))



def recorder_for(grasp) -> Recorder:
    """A recorder of a diagram built with a meshcat, its camera set on the grasp."""
    look_at_grasp(grasp.meshcat)
    return Recorder(grasp.meshcat, grasp.visualizer)
