"""A diagram built from the shipped config with some scene settings changed, run through a
sequence of basis actions: the start of the tests that judge or probe a made grasp."""

from pydrake.systems.analysis import Simulator

from grasp.config import CONFIG_DIR, load_config
from grasp.diagram import make_grasp_diagram
from grasp.simulate import parse_action_sequence, run_sequence


def shipped_config(name=None):
    """The defaults, read over with grasp/configs/<name> where a name is given."""
    return load_config(name and CONFIG_DIR / name)


def run_on_diagram(sequence, config_path=None, **scene):
    """(grasp, simulator) after `sequence` ("name:seconds,..."), on the shipped config (or
    the one read over it from `config_path`) with `scene` fields set."""
    config = load_config(config_path)
    for name, value in scene.items():
        setattr(config.scene, name, value)
    grasp = make_grasp_diagram(config)
    simulator = Simulator(grasp.diagram)
    run_sequence(grasp, parse_action_sequence(sequence), simulator=simulator)
    return grasp, simulator
