"""The worker layer (grasp/workers.py): one result on every backend (serial, local processes,
Ray), a dead worker replaced and its job run again or the death reported at once, a job's
error passed on, and no worker outliving the process that started it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from grasp import training
from grasp.config import ParallelConfig
from grasp.evaluation import ScriptedPolicy, evaluate
from grasp.objects import resolve_object
from grasp.qfunction import QFunction
from grasp.workers import WorkerDied, WorkerFailed, open_pool, start_local_ray

ray = pytest.importorskip("ray")  # the test extra installs it: CI runs these

BACKENDS = ["processes", "ray"]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """A Ray instance on this machine, 2 CPUs, for this module's tests; stopped after them.
    This module's classes travel to Ray's workers by value (they cannot import tests/)."""
    start_local_ray(2)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.shutdown()


class Jobs:
    """A world for the pool's own tests: jobs that square, die or fail."""

    def __init__(self, folder):
        self.folder = Path(folder)

    def square(self, x):
        time.sleep(0.02 * (3 - x % 3))  # later jobs end first: the order is the pool's work
        return x * x

    def pid(self, _):
        return os.getpid()

    def die_once_at_2(self, x):
        marker = self.folder / "died"
        if x == 2 and not marker.exists():
            marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        return x * x

    def die_at_1(self, x):
        if x == 1:
            os.kill(os.getpid(), signal.SIGKILL)
        return x

    def length(self, items):
        return len(items)

    def fail_at_3(self, x):
        if x == 3:
            raise ValueError(f"job {x} is bad")
        return x


def pool_of(backend, folder, retries=1):
    return open_pool(Jobs, (str(folder),), 2, ParallelConfig(backend=backend, retries=retries))


@pytest.mark.parametrize("backend,workers", [("processes", 1), ("processes", 2), ("ray", 2)])
def test_jobs_run_as_they_stood_when_map_was_called(backend, workers, tmp_path):
    """Training changes Q as each result of a round comes in; the round's later jobs were made
    from the Q before, and must run on it."""
    shared = [0, 1, 2]
    with open_pool(Jobs, (str(tmp_path),), workers, ParallelConfig(backend=backend)) as pool:
        lengths = []
        for length in pool.map("length", [shared] * 6):
            lengths.append(length)
            shared.append(len(shared))
    assert lengths == [3] * 6
    assert len(shared) == 9


@pytest.mark.parametrize("backend", BACKENDS)
def test_results_come_in_job_order_and_a_killed_worker_is_replaced(backend, tmp_path):
    with pool_of(backend, tmp_path) as pool:
        assert list(pool.map("square", range(9))) == [x * x for x in range(9)]
        before = set(pool.map("pid", range(4)))
        assert len(before) == 2  # two workers, each reused
        assert list(pool.map("die_once_at_2", range(6))) == [x * x for x in range(6)]
        assert (tmp_path / "died").exists()
        after = set(pool.map("pid", range(4)))
        assert len(after & before) == 1  # the killed worker's replacement took its place


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_worker_that_keeps_dying_is_reported_within_seconds(backend, tmp_path):
    with pool_of(backend, tmp_path, retries=1) as pool:
        began = time.perf_counter()
        with pytest.raises(WorkerDied, match="job 1.*2 times"):
            list(pool.map("die_at_1", range(4)))
        assert time.perf_counter() - began < 60
        assert list(pool.map("square", range(3))) == [0, 1, 4]  # the pool goes on


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_job_that_raises_names_its_error_and_the_pool_goes_on(backend, tmp_path):
    with pool_of(backend, tmp_path) as pool:
        with pytest.raises(WorkerFailed, match="ValueError: job 3 is bad"):
            list(pool.map("fail_at_3", range(6)))
        # Nothing of the failed map is read as the next one's.
        assert list(pool.map("square", range(5))) == [x * x for x in range(5)]


def tiny_config(backend="processes", retries=1):
    from test_training import tiny_config as tiny

    config = tiny()
    config.parallel.backend, config.parallel.retries = backend, retries
    return config


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    q = training.train(tiny_config(), out, workers=1, progress=lambda line: None)
    return q, out


def log_without_wall_times(run):
    import json

    return [{k: v for k, v in json.loads(line).items() if k != "wall_s"}
            for line in (run / "episodes.jsonl").read_text().splitlines()]


def assert_same_run(q, run, serial_run):
    q_serial, serial_out = serial_run
    np.testing.assert_array_equal(q.states, q_serial.states)
    np.testing.assert_array_equal(q.values, q_serial.values)
    np.testing.assert_array_equal(q.visits, q_serial.visits)
    assert log_without_wall_times(run) == log_without_wall_times(serial_out)


def test_ray_gives_the_serial_q_log_and_evaluation(serial_run, tmp_path):
    q = training.train(tiny_config("ray"), tmp_path, workers=2, progress=lambda line: None)
    assert_same_run(q, tmp_path, serial_run)
    config = tiny_config()
    config.evaluation.episode_time_s = 2.5
    config.evaluation.standard_shake_time_s = 0.2  # its records travel too; kept short
    # A test-set object: its model files travel to the workers inside the job.
    cone = resolve_object("cone")
    serial = evaluate(config, cone, ScriptedPolicy(), 2, 5, workers=1, out=lambda line: None)
    config.parallel.backend = "ray"
    on_ray = evaluate(config, cone, ScriptedPolicy(), 2, 5, workers=2, out=lambda line: None)
    assert on_ray["per_trial"] == serial["per_trial"]
    assert [r["trial"] for r in on_ray["per_trial"]] == [0, 1]


class _DiesOnceAtEpisode3(training.TrainingWorld):
    """Kills its own process the first time it is given episode 3 (a marker file says so)."""

    marker = None

    def episode_job(self, job):
        if job[1] == 3 and not self.marker.exists():
            self.marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        return super().episode_job(job)


def _world_that_dies_once(marker):
    def factory(config_yaml, source):
        from grasp.config import config_from_yaml

        world = _DiesOnceAtEpisode3(config_from_yaml(config_yaml), source)
        world.marker = marker
        return world
    return factory


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_worker_killed_mid_run_is_replaced_and_the_run_ends_as_an_unbroken_one(
        backend, serial_run, tmp_path, monkeypatch):
    monkeypatch.setattr(training, "training_world", _world_that_dies_once(tmp_path / "died"))
    q = training.train(tiny_config(backend), tmp_path / "run", workers=2,
                       progress=lambda line: None)
    assert (tmp_path / "died").exists(), "a worker was killed"
    assert_same_run(q, tmp_path / "run", serial_run)


def test_with_no_retries_a_killed_ray_worker_stops_the_run_at_its_checkpoint_and_resume_goes_on(
        serial_run, tmp_path, monkeypatch):
    monkeypatch.setattr(training, "training_world", _world_that_dies_once(tmp_path / "died"))
    run = tmp_path / "run"
    began = time.perf_counter()
    with pytest.raises(WorkerDied, match="--resume"):
        training.train(tiny_config("ray", retries=0), run, workers=2, progress=lambda line: None)
    assert time.perf_counter() - began < 300
    done = QFunction.load(run / "policy.npz").metadata["training"]["episodes_done"]
    assert done == 2  # the checkpoint of the first round, intact
    monkeypatch.undo()
    q = training.train(tiny_config("ray", retries=0), run, resume=True, workers=2,
                       progress=lambda line: None)
    assert_same_run(q, run, serial_run)


def _children(pid):
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def _alive(pid):
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status  # a zombie has ended; only its exit is unread


def _descendants(pid):
    found, todo = [], [pid]
    while todo:
        for child in _children(todo.pop()):
            found.append(child)
            todo.append(child)
    return found


def _command(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode()
    except (FileNotFoundError, ProcessLookupError):
        return ""


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads /proc (Linux)")
@pytest.mark.parametrize("backend", BACKENDS)
def test_workers_end_within_seconds_when_grasp_train_is_killed(backend, tmp_path):
    config = tmp_path / "small.yaml"
    config.write_text("learner:\n  episodes: 40\n  episodes_per_round: 2\n"
                      "  episode_time_s: 1.0\n  validation_trials: 0\n")
    child = subprocess.Popen([sys.executable, "-m", "grasp.cli", "train", "--config",
                              str(config), "--out", str(tmp_path / "run"), "--workers", "2",
                              "--backend", backend],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def workers():  # local: the run's children; Ray: its actors, below Ray's own processes
        if backend == "processes":
            return _children(child.pid)
        return [p for p in _descendants(child.pid) if _command(p).startswith("ray::_RayWorld")]

    try:
        deadline = time.time() + 300
        while len(workers()) < 2 and time.time() < deadline:
            time.sleep(0.2)
        started = workers()
        assert len(started) == 2, "the run started its two workers"
        time.sleep(2)  # mid-run: the workers are building their worlds or running episodes
        everything = _descendants(child.pid)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    try:
        deadline = time.time() + 10
        while any(_alive(p) for p in started) and time.time() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in started), "workers outlived the killed run"
    finally:
        for pid in everything:  # Ray's own agents may linger (see the README): not ours
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_the_round_model_against_rounds_worked_by_hand():
    from grasp.bench import round_model

    # 8 episodes of 2 s on 4 workers: two episodes each, 4 s, then 8 merges of 10 ms.
    per_episode, use = round_model([2.0], 0.01, 0.0, workers=4, round_size=8)
    assert per_episode == pytest.approx((4.0 + 0.08) / 8)
    assert use == pytest.approx(2.0 / (4 * 0.51))
    # A job's transfer is worker time that is not an episode's.
    per_episode, use = round_model([1.0], 0.0, 0.5, workers=3, round_size=3)
    assert per_episode == pytest.approx(0.5) and use == pytest.approx(1 / 1.5)
    # Uneven episodes: a round of one waits for its one episode, whatever the workers.
    per_episode, use = round_model([1.0, 3.0], 0.0, 0.0, workers=4, round_size=1, rounds=2000)
    assert per_episode == pytest.approx(2.0, rel=0.05) and use == pytest.approx(0.25, rel=0.05)
