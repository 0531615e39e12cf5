"""Where jobs run: in this process, in local worker processes, or on a Ray cluster.

A pool's workers each build one *world* (the diagrams its jobs need, built once and reused)
by calling `factory(*args)`, then run that world's methods on jobs. `Pool.map` gives the
results in job order, each as soon as it and every job before it are done, whatever the
backend and the number of workers. Every job is taken as it stands when `map` is called
(pickled there), so a caller may change what its jobs refer to while results come in (training
applies each episode's updates to the Q-function the next jobs of the round were made from):
with jobs that depend only on their arguments, one seed gives one result on every backend.

A worker that dies (killed, out of memory, a crash) is replaced and its job run again on the
new worker, up to `ParallelConfig.retries` times; past that the pool raises WorkerDied at once
rather than waiting. Local workers end when the process that started them ends, however it
ends: on Linux the kernel kills them (PR_SET_PDEATHSIG); elsewhere they poll their parent.
"""

import collections
import ctypes
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import sys
import threading
import traceback

BACKENDS = ("processes", "ray")
PARENT_POLL_S = 0.5


class WorkerDied(RuntimeError):
    """A worker ended without returning its job (killed, out of memory, crashed), more often
    than the pool retries."""


class ClusterError(ConnectionError):
    """A Ray cluster that cannot be reached or joined at the address given."""


class WorkerFailed(RuntimeError):
    """A job raised in a worker; the message carries the worker's traceback."""


def worker_count(requested: int, backend: str = "processes") -> int:
    """`requested` workers, or with 0 one per CPU: of this machine, or of the Ray cluster."""
    if requested > 0:
        return requested
    if backend == "ray":
        import ray

        return max(1, int(ray.cluster_resources().get("CPU", 1)))
    return os.cpu_count() or 1


def open_pool(factory, args, workers: int, parallel, most=None):
    """A pool of worlds built by `factory(*args)`: `workers` of them (0: one per CPU), never
    more than `most` (the most jobs a map will have); `parallel` (a ParallelConfig) picks the
    backend. One worker on local processes runs in this process."""
    if parallel.backend == "ray":
        return RayPool(factory, args, workers, parallel.address, parallel.retries, most)
    workers = min(worker_count(workers), most or math.inf)
    if workers <= 1:
        return SerialPool(factory, args)
    return ProcessPool(factory, args, workers, parallel.retries)


def freeze(jobs) -> list:
    """The jobs as they stand now, each pickled: what `map` runs, whenever it runs them."""
    return [pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL) for job in jobs]


def thaw(job: bytes):
    return pickle.loads(job)


class _Pool:
    """What every pool is: a context manager that closes it, and `map(method, jobs)`, the
    results of `world.method(job)` in job order, as they come."""

    def map(self, method, jobs):
        return self._results(method, freeze(jobs))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SerialPool(_Pool):
    """The world in this process; jobs run one after another."""

    backend = "serial"
    workers = 1

    def __init__(self, factory, args):
        self.world = factory(*args)

    def _results(self, method, jobs):
        run = getattr(self.world, method)
        return (run(thaw(job)) for job in jobs)

    def close(self):
        self.world = None


# --- the scheduling both remote backends share ----------------------------------------------
class _Scheduler(_Pool):
    """Keeps every worker busy with one job, replaces a dead worker and runs its job again,
    and yields results in job order. A backend supplies _start (a new worker), _send (a job
    to a slot's worker), _wait (the outcomes of the first jobs to end) and _discard (a worker)."""

    retries = 1
    slots: list  # a worker per slot; None where one was discarded and not yet replaced

    def _submit(self, slot, method, job):
        if self.slots[slot] is None:
            self.slots[slot] = self._start()
        self._send(slot, method, job)

    def _replace(self, slot):
        """Discards the slot's worker; a new one starts with the slot's next job."""
        if self.slots[slot] is not None:
            self._discard(self.slots[slot])
            self.slots[slot] = None

    def _abandon(self, slots):
        for slot in slots:  # its result would arrive out of turn
            self._replace(slot)

    def _results(self, method, jobs):
        pending = collections.deque(range(len(jobs)))
        running = {}  # worker slot -> index of its job
        done, deaths, next_index = {}, collections.Counter(), 0
        try:
            while next_index < len(jobs):
                for slot in range(len(self.slots)):
                    if slot not in running and pending:
                        k = pending.popleft()
                        self._submit(slot, method, jobs[k])
                        running[slot] = k
                for slot, outcome, value in self._wait(list(running)):
                    k = running.pop(slot)
                    if outcome == "died":
                        deaths[k] += 1
                        if deaths[k] > self.retries:
                            raise WorkerDied(f"a {self.backend} worker died running job {k} "
                                             f"({value}), {deaths[k]} times")
                        self._replace(slot)
                        pending.appendleft(k)
                    elif outcome == "failed":
                        raise WorkerFailed(f"job {k} raised in a {self.backend} worker:\n"
                                           f"{value}")
                    else:
                        done[k] = value
                while next_index in done:
                    yield done.pop(next_index)
                    next_index += 1
        finally:
            # A map left early (its caller stopped, or a job failed) must not leave results
            # in flight for the next map to read as its own.
            self._abandon(list(running))


# --- local processes ------------------------------------------------------------------------
def _die_with_parent(parent_pid):
    if sys.platform.startswith("linux"):
        try:  # the kernel sends SIGKILL when the parent ends, even killed with SIGKILL
            if ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL) == 0:  # PDEATHSIG
                if os.getppid() != parent_pid:  # it ended before the call took hold
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass

    def watch():  # elsewhere: a parent gone means a new parent pid
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            threading.Event().wait(PARENT_POLL_S)

    threading.Thread(target=watch, daemon=True).start()


def _serve(connection, factory, args, parent_pid):
    """A worker process: builds its world, then runs (method, job) messages until told to
    stop or its parent goes."""
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        world = factory(*args)
    except BaseException:
        world, setup_error = None, traceback.format_exc()
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        method, job = message
        if world is None:
            connection.send(("failed", setup_error))
            continue
        try:
            connection.send(("ok", getattr(world, method)(thaw(job))))
        except Exception:
            connection.send(("failed", traceback.format_exc()))


class _LocalWorker:
    def __init__(self, context, factory, args):
        self.connection, child_end = context.Pipe()
        self.process = context.Process(target=_serve, daemon=True,
                                       args=(child_end, factory, args, os.getpid()))
        self.process.start()
        child_end.close()

    def stop(self, wait=True):
        try:
            self.connection.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.process.join(timeout=5 if wait else 0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()


class ProcessPool(_Scheduler):
    """Worker processes on this machine (fork where there is one: workers start at once and
    a user's script needs no __main__ guard)."""

    backend = "processes"

    def __init__(self, factory, args, workers, retries=1):
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.context = multiprocessing.get_context(method)
        self.factory, self.args, self.retries = factory, args, retries
        self.slots = [self._start() for _ in range(workers)]
        self.workers = workers

    def pids(self):
        return [w.process.pid for w in self.slots if w is not None]

    def _send(self, slot, method, job):
        try:
            self.slots[slot].connection.send((method, job))
        except (BrokenPipeError, OSError):
            pass  # dead already: its sentinel says so

    def _wait(self, slots):
        workers = {s: self.slots[s] for s in slots}
        handles = [w.connection for w in workers.values()] + \
                  [w.process.sentinel for w in workers.values()]
        ready = set(multiprocessing.connection.wait(handles))
        outcomes = []
        for slot, worker in workers.items():
            if worker.connection in ready:
                try:
                    outcome, value = worker.connection.recv()
                except (EOFError, OSError):
                    outcome, value = "died", self._exit_of(worker)
                outcomes.append((slot, outcome, value))
            elif worker.process.sentinel in ready:
                outcomes.append((slot, "died", self._exit_of(worker)))
        return outcomes

    @staticmethod
    def _exit_of(worker):
        worker.process.join(timeout=1)
        code = worker.process.exitcode
        if code is not None and code < 0:
            return f"pid {worker.process.pid}, signal {signal.Signals(-code).name}"
        return f"pid {worker.process.pid}, exit code {code}"

    def _start(self):
        return _LocalWorker(self.context, self.factory, self.args)

    def _discard(self, worker):
        worker.stop(wait=False)

    def close(self):
        for worker in self.slots:
            if worker is not None:
                worker.stop()
        self.slots = []


# --- Ray ------------------------------------------------------------------------------------
class _RayWorld:
    """A Ray actor holding one world."""

    def __init__(self, factory, args):
        self.world = factory(*args)

    def pid(self):
        return os.getpid()

    def run(self, method, job):
        return getattr(self.world, method)(thaw(job))


# Quiet: no dashboard, no banner, no worker output relayed (jobs print nothing; errors come
# back with their results).
RAY_OPTIONS = dict(include_dashboard=False, logging_level=logging.WARNING,
                   configure_logging=True, log_to_driver=False)


def start_local_ray(cpus: int):
    """A Ray instance on this machine with `cpus` CPUs, for this process (Ray stops it when
    the process exits, or at ray.shutdown())."""
    require_ray().init(num_cpus=cpus, **RAY_OPTIONS)


def require_ray():
    try:
        import ray
    except ImportError:
        raise ImportError("the ray backend needs Ray: pip install -e '.[ray]'") from None
    return ray


def split_address(address: str):
    """(host, port) of a HOST:PORT or ray://HOST:PORT address; None for anything else."""
    rest = address.removeprefix("ray://")
    host, _, port = rest.rpartition(":")
    return (host, int(port)) if host and port.isdigit() else None


def _join(ray, address, options):
    """ray.init at `address`, or one line saying why not. An address where nothing listens
    would keep ray.init retrying for minutes: it is tried first, for a few seconds."""
    import socket

    where = split_address(address)
    if where is not None:
        try:
            socket.create_connection(where, timeout=5).close()
        except OSError as e:
            raise ClusterError(f"parallel.address {address}: no Ray head answers there "
                               f"({(e.strerror or str(e) or type(e).__name__).lower()})") \
                from None
    try:
        ray.init(address=address, **options)
    except (ConnectionError, RuntimeError, ValueError) as e:
        text = " ".join(str(e).split())
        raise ClusterError(f"parallel.address {address}: cannot join a Ray cluster "
                           f"({text[:200]})") from None


class RayPool(_Scheduler):
    """Ray actors, on this machine (a local Ray instance, started by the first pool that needs
    one and kept for the process's later pools: Ray stops it when the process exits) or on the
    cluster at `address` ("auto": the one this machine has joined with `ray start`). What
    travels to the actors is the factory's arguments, pickled: for grasp's worlds, the config
    as YAML text and the object's model files (see objects.portable_source)."""

    backend = "ray"

    def __init__(self, factory, args, workers, address="", retries=1, most=None):
        ray = require_ray()
        self.ray, self.retries = ray, retries
        if not ray.is_initialized():
            if address:
                _join(ray, address, RAY_OPTIONS)
            else:
                start_local_ray(max(worker_count(0), workers))
        # An actor takes a CPU: more actors than the cluster has CPUs would wait forever.
        cpus = worker_count(0, "ray")
        workers = min(workers or cpus, cpus, most or math.inf)
        # Ray itself restarts nothing: a dead actor is replaced, and its job run again, by the
        # same rule as a local worker (retries), on whichever node has a CPU free.
        self.actor_class = ray.remote(num_cpus=1, max_restarts=0)(_RayWorld)
        self.args = ray.put(tuple(args))
        self.factory = factory
        self.slots = [self._start() for _ in range(workers)]
        self.workers = workers
        self.in_flight = {}  # slot -> the job's ObjectRef

    def pids(self):
        return self.ray.get([actor.pid.remote() for actor in self.slots if actor is not None])

    def _send(self, slot, method, job):
        self.in_flight[slot] = self.slots[slot].run.remote(method, job)

    def _wait(self, slots):
        refs = {self.in_flight[s]: s for s in slots}
        ready, _ = self.ray.wait(list(refs), num_returns=1)
        outcomes = []
        for ref in ready:
            slot = refs[ref]
            del self.in_flight[slot]
            try:
                outcomes.append((slot, "ok", self.ray.get(ref)))
            except self.ray.exceptions.RayActorError as e:
                outcomes.append((slot, "died", " ".join(str(e).split())[:200]))
            except self.ray.exceptions.RayTaskError as e:
                outcomes.append((slot, "failed", str(e)))
        return outcomes

    def _start(self):
        return self.actor_class.remote(self.factory, self.args)

    def _discard(self, actor):
        self.ray.kill(actor, no_restart=True)

    def close(self):
        for actor in self.slots:
            if actor is not None:
                self.ray.kill(actor, no_restart=True)
        self.slots = []
