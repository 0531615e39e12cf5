"""The Q-function: a nearest-neighbour approximator of Q(s, a), grown incrementally.

States are compared after dividing each dimension by its scale (metres, m/s, radians: set in
config), so that one unit of scaled distance means the same thing in every dimension; a
dimension of infinite scale is kept with the state (the strategy rules read it) but not
compared. A state farther than the novelty threshold h from its nearest stored state is added;
otherwise that neighbour stands for it (it is aliased) and its values are the ones read and
updated.

Look-ups are exact: a k-d tree indexes the states stored at its last rebuild, and the few
states added since are searched by brute force; the tree is rebuilt every `rebuild_every`
additions. Saved as explicit arrays plus JSON metadata in one `.npz` file, written atomically.
"""

import json
import zipfile
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from grasp.atomic import atomic_output

FORMAT_VERSION = 1
KERNEL_READS = ("values", "advantages")


class PolicyFileError(ValueError):
    """A saved Q-function that cannot be loaded: missing, truncated, or of another kind."""


def _read_only(view):
    view.flags.writeable = False
    return view


def _widened(bound):
    """A search bound a little wider than `bound`, so that rounding in the k-d tree's own
    distances never drops a state that the exact test against `bound` keeps."""
    return bound * (1.0 + 1e-9) + 1e-12


class QFunction:
    def __init__(self, state_names, action_names, scales, novelty_threshold, *,
                 initial_value=0.0, rebuild_every=128, metadata=None, reach=np.inf,
                 neighbours=1, kernel_width=1.0, kernel_read="values"):
        self.state_names = tuple(state_names)
        self.action_names = tuple(action_names)
        self.scales = np.asarray(scales, dtype=float)
        if (self.scales.shape != (len(self.state_names),) or np.any(self.scales <= 0)
                or np.isnan(self.scales).any()):
            raise ValueError(f"scales must be {len(self.state_names)} positive numbers "
                             "(infinite: not compared)")
        compared = np.isfinite(self.scales)
        # The dimensions compared, as indices; None when all are (no copy at each look-up).
        self._compared = None if compared.all() else np.flatnonzero(compared)
        self._compared_scales = self.scales[compared]
        if not novelty_threshold > 0:
            raise ValueError(f"novelty threshold must be positive, got {novelty_threshold}")
        self.novelty_threshold = float(novelty_threshold)
        # A stored state's learned values speak for states within `reach` of it (scaled
        # units); beyond, only the initial value and the strategy rules do.
        if not reach >= novelty_threshold:
            raise ValueError(f"reach must be at least the novelty threshold "
                             f"{novelty_threshold}, got {reach}")
        self.reach = float(reach)
        # How values are read (see `learned`): from the nearest stored state (1, the paper),
        # or averaged over the k nearest within reach, weighted by a Gaussian of their
        # distance (`kernel_width`, scaled units) and by how often each action was tried.
        if int(neighbours) < 1 or not kernel_width > 0:
            raise ValueError(f"neighbours must be at least 1 and kernel_width positive, got "
                             f"{neighbours} and {kernel_width}")
        self.neighbours = int(neighbours)
        self.kernel_width = float(kernel_width)
        # What the kernel averages (see `_kernel_values`): each action's values where it was
        # tried ("values"), or its advantage over the best action tried at the same stored
        # state, added to the average of those bests ("advantages").
        if kernel_read not in KERNEL_READS:
            raise ValueError(f"kernel_read must be one of {', '.join(KERNEL_READS)}, got "
                             f"{kernel_read!r}")
        self.kernel_read = kernel_read
        self.initial_value = float(initial_value)
        self.rebuild_every = int(rebuild_every)
        self.metadata = dict(metadata or {})
        n, a = len(self.state_names), len(self.action_names)
        self._scaled = np.zeros((0, int(compared.sum())))
        self._states = np.zeros((0, n))
        self._values = np.zeros((0, a))
        self._visits = np.zeros((0, a), dtype=np.int64)
        self._bonus = np.zeros((0, a))  # what strategy rules added to each value
        self._squared_norms = np.zeros(0)
        # What the advantages read (`_kernel_values`) takes of each stored state, kept with
        # its values (`_refresh`): the best learned value of the actions tried there (0 where
        # none was), whether one was, and each action's learned value less that best.
        self._best = np.zeros(0)
        self._some = np.zeros(0, dtype=bool)
        self._advantage = np.zeros((0, a))
        self.rules = []
        self._size = 0
        self._tree = None
        self._tree_size = 0

    # --- size and arrays -------------------------------------------------------------
    def __len__(self):
        return self._size

    # The arrays are read-only views: values change through `add`, `assign`, `update` and
    # `inject`, which keep what the reads derive from them in step.
    @property
    def states(self):
        return _read_only(self._states[:self._size])

    @property
    def values(self):
        return _read_only(self._values[:self._size])

    @property
    def visits(self):
        return _read_only(self._visits[:self._size])

    @property
    def bonus(self):
        return _read_only(self._bonus[:self._size])

    def _grow(self):
        capacity = max(64, 2 * len(self._states))
        for name in ("_scaled", "_states", "_values", "_visits", "_bonus", "_squared_norms",
                     "_best", "_some", "_advantage"):
            old = getattr(self, name)
            new = np.zeros((capacity,) + old.shape[1:], dtype=old.dtype)
            new[:len(old)] = old
            setattr(self, name, new)

    @property
    def unit_steps(self):
        """One scale unit in each variable, 0 in one the look-up does not compare: what moves
        a state by a known scaled distance."""
        return np.where(np.isfinite(self.scales), self.scales, 0.0)

    # --- look-ups ---------------------------------------------------------------------
    def scale(self, state):
        state = np.asarray(state, dtype=float)
        if state.shape != self.scales.shape:
            raise ValueError(f"state must have {len(self.scales)} values, got {state.shape}")
        if not np.isfinite(state).all():
            raise ValueError("state contains NaN or infinite values")
        if self._compared is None:
            return state / self.scales
        return state[self._compared] / self._compared_scales

    def nearest(self, state):
        """(index, scaled distance) of the nearest stored state; (-1, inf) when empty."""
        return self._nearest_scaled(self.scale(state))

    def _nearest_scaled(self, x, within=np.inf):
        """(index, scaled distance) of the nearest stored state; with `within`, (-1, inf) may
        also stand for "none in the tree within `within`" (the bound prunes its search)."""
        best, best_distance = -1, np.inf
        if self._tree is not None:
            distance, index = self._tree.query(x, distance_upper_bound=_widened(within))
            if index < self._tree_size:
                best, best_distance = int(index), float(distance)
        if self._tree_size < self._size:
            # |t − x|² = |t|² − 2 t·x + |x|², with |t|² kept as states are added.
            tail = self._scaled[self._tree_size:self._size]
            squared = self._squared_norms[self._tree_size:self._size] - 2.0 * (tail @ x)
            k = int(np.argmin(squared))
            distance = float(np.sqrt(max(squared[k] + x @ x, 0.0)))
            if distance < best_distance:
                best, best_distance = self._tree_size + k, distance
        return best, best_distance

    def _k_nearest_scaled(self, x, k, within=np.inf):
        """(indices, scaled distances) of the k nearest stored states no farther than
        `within`, nearest first."""
        tree_size = self._tree_size
        if self._tree is not None:
            # The bound prunes the tree's search: of states mostly far apart, few lie within
            # reach. The exact test is `within`, below.
            _, candidates = self._tree.query(x, k=min(k, tree_size),
                                             distance_upper_bound=_widened(within))
            if not isinstance(candidates, np.ndarray):  # one neighbour: a plain int
                candidates = np.array([candidates])
            if candidates[-1] == tree_size:  # the size marks "none", found last
                candidates = candidates[candidates < tree_size]
        else:
            candidates = np.zeros(0, dtype=np.intp)
        if tree_size < self._size:
            candidates = np.concatenate([candidates, np.arange(tree_size, self._size)])
        if not len(candidates):
            return candidates, np.zeros(0)
        # Every candidate's distance computed one way, in index order, wherever it was found:
        # a run resumed from its file (whose tree holds every state) then reads, bit for bit,
        # what the unbroken run read from its tree and its newer states. (This is
        # np.linalg.norm's own sum, without its overhead.)
        candidates.sort()
        difference = self._scaled.take(candidates, axis=0)
        difference -= x
        difference *= difference
        distances = np.sqrt(np.add.reduce(difference, axis=1))
        order = np.argsort(distances, kind="stable")[:k]
        indices, distances = candidates.take(order), distances.take(order)
        if distances[-1] > within:
            # Nearest first: those within reach are a prefix.
            near = int(np.searchsorted(distances, within, side="right"))
            indices, distances = indices[:near], distances[:near]
        return indices, distances

    def _kernel_values(self, state):
        """Per action, what the k nearest stored states within reach say of its value (the
        initial value where none tried it), and the distance-weighted count of those tries.

        "values": the visit- and distance-weighted average of the action's learned values.
        Each action is averaged over the neighbours where it was tried, and those differ from
        action to action: one tried only at a neighbour far off, where values run high, reads
        that neighbour's value whole, and can outbid an action tried at every neighbour.
        "advantages": the action's value less the best tried at the same neighbour, averaged
        the same way, plus the distance-weighted average of the neighbours' bests: actions are
        compared where they were tried together."""
        indices, distances = self._k_nearest_scaled(self.scale(state), self.neighbours,
                                                    self.reach)
        if not len(indices):  # no stored state within reach: what an empty average gives
            return np.full(len(self.action_names), self.initial_value), \
                np.zeros(len(self.action_names))
        kernel = np.exp(-0.5 * (distances / self.kernel_width) ** 2)
        weights = kernel[:, None] * self._visits.take(indices, axis=0)
        total = np.add.reduce(weights, axis=0)
        every = total.min() > 0  # every action tried: the untried's stand-ins change nothing
        if self.kernel_read == "advantages":
            some = self._some.take(indices)  # the neighbours where something was tried
            tried_somewhere = np.count_nonzero(some)
            if not tried_somewhere:
                return np.full(len(self.action_names), self.initial_value), total
            # (kernel[some] is kernel itself, summed in the same order, where all were tried)
            weight = kernel.sum() if tried_somewhere == len(some) else kernel[some].sum()
            value = (kernel @ self._best.take(indices)) / weight
            learned = self._advantage.take(indices, axis=0)
            learned *= weights
            if every:
                return value + np.add.reduce(learned, axis=0) / total, total
            tried = total > 0
            read = value + np.add.reduce(learned, axis=0) / np.where(tried, total, 1.0)
            return np.where(tried, read, self.initial_value), total
        learned = self._values.take(indices, axis=0)
        learned -= self._bonus.take(indices, axis=0)
        learned *= weights
        if every:
            return np.add.reduce(learned, axis=0) / total, total
        tried = total > 0
        average = np.add.reduce(learned, axis=0) / np.where(tried, total, 1.0)
        return np.where(tried, average, self.initial_value), total

    def tries(self, index, state):
        """How often each action has been tried at `state` (at its stored state `index`; with
        several neighbours, around it, weighted by distance): training's exploration reads it."""
        return self.learned_and_tries(index, state)[1]

    def add(self, state, values=None, visits=None):
        """Stores a state (with the initial values, or the given ones, and no tries, or the
        given counts); returns its index."""
        x = self.scale(state)
        if self._size == len(self._states):
            self._grow()
        i = self._size
        self._scaled[i] = x
        self._squared_norms[i] = x @ x
        self._states[i] = state
        self._values[i] = self.initial_value if values is None else values
        self._visits[i] = 0 if visits is None else visits
        self._bonus[i] = 0.0
        self._size += 1
        for rule in self.rules:
            self._apply(rule, i)
        self._refresh(i)
        if self._size - self._tree_size >= self.rebuild_every:
            self._rebuild()
        return i

    def _rebuild(self):
        self._tree = cKDTree(self._scaled[:self._size])
        self._tree_size = self._size

    def index_for(self, state, *, grow=True):
        """The stored state that stands for `state`: its nearest neighbour within h, or a new
        entry when there is none (and `grow`). Returns (index, added)."""
        index, distance = self.nearest(state)
        if index >= 0 and (distance <= self.novelty_threshold or not grow):
            return index, False
        if not grow:
            return -1, False
        # A new state starts from its nearest neighbour's values, when it has one (less what
        # strategy rules added there: the rules add their own where they hold).
        values = self._values[index] - self._bonus[index] if index >= 0 else None
        return self.add(state, values), True

    # --- strategy injection ------------------------------------------------------------
    def inject(self, rule):
        """Applies a strategy rule (grasp.strategy.Rule) to the stored states where it holds,
        and to every state stored later; returns how many stored states it changed."""
        self.rules.append(rule)
        changed = [i for i in range(self._size) if self._apply(rule, i)]
        self._refresh(changed)
        return len(changed)

    def _apply(self, rule, i) -> bool:
        if not rule.holds(self._states[i]):
            return False
        self._values[i, rule.action] += rule.amount
        self._bonus[i, rule.action] += rule.amount
        return True

    def _refresh(self, rows):
        """Recomputes what the advantages read takes of stored states `rows` (an index or a
        list) from their values, rule amounts and tries, as the read once computed it at
        every look-up."""
        rows = np.atleast_1d(np.asarray(rows, dtype=np.intp))
        if not len(rows):
            return
        learned = self._values[rows] - self._bonus[rows]
        best = np.where(self._visits[rows] > 0, learned, -np.inf).max(axis=1)
        some = np.isfinite(best)
        best = np.where(some, best, 0.0)
        self._best[rows], self._some[rows] = best, some
        self._advantage[rows] = learned - best[:, None]

    def rule_bonus(self, state) -> np.ndarray:
        """What the strategy rules add to Q(state, ·), judged at `state` itself."""
        bonus = np.zeros(len(self.action_names))
        for rule in self.rules:
            if rule.holds(state):
                bonus[rule.action] += rule.amount
        return bonus

    def q_at(self, index, state):
        """Q(state, ·) read at stored state `index`: its learned values, with the rules judged
        at `state` in place of the ones judged where the neighbour lies. A rule's region so has
        a sharp edge even where the stored states are sparse (an unseen object, a new angle):
        "near the object, prefer close" holds near the object, not near the nearest memory.
        (With several neighbours, the learned values are read around `state` itself.)"""
        return self.bootstrap(index, state) + self.rule_bonus(state)

    def bootstrap(self, index, state):
        """The learned values a target reads at `state`, aliased by stored state `index`."""
        if self.neighbours > 1:
            return self._kernel_values(state)[0]
        return self._values[index] - self._bonus[index]  # the tries are not needed here

    def learned_and_tries(self, index, state):
        """`bootstrap` and `tries` from one search of the neighbours: what a training
        decision reads."""
        if self.neighbours > 1:
            return self._kernel_values(state)
        return self._values[index] - self._bonus[index], self._visits[index].astype(float)

    def q_near(self, index, distance, state):
        """Q(state, ·) given its nearest stored state and the distance to it: that state's
        learned values if it is within reach, else the initial values; the rules judged at
        state."""
        if self.neighbours == 1 and (index < 0 or distance > self.reach):
            return np.full(len(self.action_names), self.initial_value) + self.rule_bonus(state)
        if index < 0:
            return np.full(len(self.action_names), self.initial_value) + self.rule_bonus(state)
        return self.q_at(index, state)

    def q(self, state):
        """Q(s, ·) from the nearest stored state within reach (else the initial values), with
        the strategy rules judged at s."""
        if self.neighbours > 1 and self._size:  # the kernel searches its own k nearest
            return self._kernel_values(state)[0] + self.rule_bonus(state)
        # Beyond reach the nearest state's values are not read: the search may stop there.
        index, distance = self._nearest_scaled(self.scale(state), self.reach)
        return self.q_near(index, distance, state)

    def greedy(self, state) -> int:
        """The action of highest value, Q(s, ·) as `q` reads it; of equals, the one tried most
        near s (then the first). The advantages read gives equal values to actions that were
        each the best wherever tried: the evidence, not the action's number, decides."""
        if self.neighbours > 1 and self._size:
            learned, tries = self._kernel_values(state)
            values = (learned + self.rule_bonus(state)) if self.rules else learned
            best = (values == values.max()).nonzero()[0]
            return int(best[0]) if len(best) == 1 else int(best[np.argmax(tries[best])])
        return int(np.argmax(self.q(state)))

    def learned_values(self, index):
        """The values training has learned at stored state `index`, without what rules add."""
        return self._values[index] - self._bonus[index]

    def learned(self, state):
        """The learned values at the nearest stored state (the initial values when empty);
        with several neighbours, their average around `state`."""
        index, _ = self.nearest(state)
        if index < 0:
            return np.full(len(self.action_names), self.initial_value)
        return self.bootstrap(index, state)

    # Training works on the learned values alone: targets bootstrap from them and updates move
    # them, so a rule's amount shifts the choice of action without leaking, discounted, into
    # the values of the states before it (which would let a rule's amount, not the reward,
    # decide what training learns).
    def assign(self, index, action, value):
        """Learned Q[index, action] = value (value iteration writes its values this way)."""
        self._values[index, action] = value + self._bonus[index, action]
        self._visits[index, action] += 1
        self._refresh(index)

    def update(self, index, action, target, learning_rate):
        """Learned Q[index, action] += α (target − learned Q[index, action]); returns the
        change."""
        change = learning_rate * (target - self.learned_values(index)[action])
        self._values[index, action] += change
        self._visits[index, action] += 1
        self._refresh(index)
        return change

    # --- runs trained apart, read as one ----------------------------------------------
    _READ_SETTINGS = ("state_names", "action_names", "novelty_threshold", "initial_value",
                      "reach", "neighbours", "kernel_width", "kernel_read")

    @classmethod
    def union(cls, tables, names=None):
        """One table holding every stored state of `tables` (runs trained apart: other seeds,
        other machines), each with its values, tries and rule amounts as they were. With
        several neighbours a read then averages the evidence of every run near the state
        read, weighted as within one run. The tables must read alike (names, scales, h,
        reach, neighbours, kernel width and read, initial value, rules); `names` (one per
        table, for the error) default to their positions."""
        tables = list(tables)
        if not tables:
            raise ValueError("union: no tables given")
        names = list(names) if names is not None else [f"table {i}" for i in
                                                       range(len(tables))]
        first = tables[0]
        rules = [(r.where, r.action, r.amount) for r in first.rules]
        for name, table in zip(names[1:], tables[1:]):
            for setting in cls._READ_SETTINGS:
                mine, theirs = getattr(table, setting), getattr(first, setting)
                if mine != theirs:
                    raise ValueError(f"{name}: its {setting} ({mine}) is not {names[0]}'s "
                                     f"({theirs})")
            if not np.array_equal(table.scales, first.scales):
                raise ValueError(f"{name}: its scales differ from {names[0]}'s")
            if [(r.where, r.action, r.amount) for r in table.rules] != rules:
                raise ValueError(f"{name}: its strategy rules differ from {names[0]}'s")
        done = [t.metadata.get("training", {}) for t in tables]
        metadata = {"union_of": len(tables), "config_yaml": first.metadata.get("config_yaml"),
                    "training": {"episodes_done": sum(d.get("episodes_done", 0) for d in done),
                                 "grasps": sum(d.get("grasps", 0) for d in done),
                                 "wall_s": sum(d.get("wall_s", 0.0) for d in done),
                                 "value_iteration_done": all(d.get("value_iteration_done",
                                                                   False) for d in done)}}
        union = cls(first.state_names, first.action_names, first.scales,
                    first.novelty_threshold, initial_value=first.initial_value,
                    rebuild_every=first.rebuild_every, metadata=metadata, reach=first.reach,
                    neighbours=first.neighbours, kernel_width=first.kernel_width,
                    kernel_read=first.kernel_read)
        for table in tables:
            union._append(table.states, table.values, table.visits, table.bonus)
        union.rules = list(first.rules)
        return union

    def _append(self, states, values, visits, bonus):
        """Stores rows as they were saved (their rule amounts included: call it before the
        rules are set), then builds the tree over all once. What `add` would store row by
        row, bit for bit (each scaled state's squared norm from the same dot product), without
        its tree rebuilt every `rebuild_every` rows: a table of n states loads in O(n log n)."""
        if self.rules:
            raise ValueError("_append: the stored rows carry their rule amounts; set the "
                             "rules after")
        states = np.asarray(states, dtype=float)
        count = len(states)
        scaled = [self.scale(state) for state in states]  # (each checked as `add` checks it)
        begin, end = self._size, self._size + count
        while len(self._states) < end:
            self._grow()
        if count:
            self._scaled[begin:end] = scaled
            self._squared_norms[begin:end] = [x @ x for x in scaled]
            self._states[begin:end] = states
            self._values[begin:end] = values
            self._visits[begin:end] = visits
            self._bonus[begin:end] = bonus
        self._size = end
        self._refresh(np.arange(begin, end))
        self._rebuild()

    # --- saving and loading ----------------------------------------------------------
    def save(self, path):
        """Writes arrays and metadata to one .npz file, through a temporary file and a rename."""
        metadata = {
            "format_version": FORMAT_VERSION, "state_names": list(self.state_names),
            "action_names": list(self.action_names),
            "scales": [s if np.isfinite(s) else None for s in self.scales.tolist()],
            "novelty_threshold": self.novelty_threshold, "initial_value": self.initial_value,
            "reach": self.reach if np.isfinite(self.reach) else None,
            "neighbours": self.neighbours, "kernel_width": self.kernel_width,
            "kernel_read": self.kernel_read,
            "rebuild_every": self.rebuild_every, "size": self._size, "config": self.metadata,
            "strategies": [{"where": r.where, "prefer": self.action_names[r.action],
                            "by": r.amount} for r in self.rules],
        }
        with atomic_output(path) as f:
            np.savez(f, states=self.states, values=self.values, visits=self.visits,
                     bonus=self.bonus, metadata=np.array(json.dumps(metadata)))

    @classmethod
    def load(cls, path, *, expect_state_names=None, expect_action_names=None):
        path = Path(path)
        if path.is_dir():
            raise PolicyFileError(f"{path}: is a folder; expected a policy file (.npz from "
                                  "grasp train)")
        if not path.is_file():
            raise PolicyFileError(f"{path}: no such policy file")
        if not zipfile.is_zipfile(path):
            raise PolicyFileError(f"{path}: not a readable policy file: not an .npz archive "
                                  "(a policy is the .npz file grasp train writes)")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in ("states", "values", "visits", "bonus",
                                               "metadata")}
            metadata = json.loads(str(arrays["metadata"]))
        except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError, TypeError) as e:
            raise PolicyFileError(f"{path}: not a readable policy file "
                                  f"({type(e).__name__}: {e})") from None
        version = metadata.get("format_version")
        if version != FORMAT_VERSION:
            raise PolicyFileError(f"{path}: policy format version {version}, expected "
                                  f"{FORMAT_VERSION}")
        for expected, key in ((expect_state_names, "state_names"),
                              (expect_action_names, "action_names")):
            if expected is not None and tuple(metadata[key]) != tuple(expected):
                missing = [n for n in expected if n not in metadata[key]]
                extra = [n for n in metadata[key] if n not in expected]
                what = "; ".join(part for part in (
                    f"it lacks {', '.join(missing)}" if missing else "",
                    f"this build has no {', '.join(extra)}" if extra else "") if part)
                raise PolicyFileError(f"{path}: its {key} ({len(metadata[key])}) differ from "
                                      f"this build's ({len(expected)})"
                                      f"{': ' + what if what else ''}; train it again with "
                                      "this build")
        scales = [np.inf if s is None else s for s in metadata["scales"]]
        q = cls(metadata["state_names"], metadata["action_names"], scales,
                metadata["novelty_threshold"], initial_value=metadata["initial_value"],
                reach=np.inf if metadata.get("reach") is None else metadata["reach"],
                neighbours=metadata.get("neighbours", 1),
                kernel_width=metadata.get("kernel_width", 1.0),
                kernel_read=metadata.get("kernel_read", "values"),
                rebuild_every=metadata["rebuild_every"], metadata=metadata["config"])
        states, values, visits = arrays["states"], arrays["values"], arrays["visits"]
        bonus = arrays["bonus"]
        n, a = len(q.state_names), len(q.action_names)
        if (states.shape != (metadata["size"], n) or values.shape != (metadata["size"], a)
                or visits.shape != values.shape or bonus.shape != values.shape):
            raise PolicyFileError(f"{path}: arrays of shape {states.shape}, {values.shape} do "
                                  f"not match {metadata['size']} states x {n} variables x {a} "
                                  "actions")
        q._append(states, values, visits, bonus)
        # Rules apply to states stored from now on; the stored ones carry them already.
        from grasp.strategy import parse_rule
        q.rules = [parse_rule(r["where"], r["prefer"], r["by"]) for r in metadata.get("strategies", [])]
        return q
