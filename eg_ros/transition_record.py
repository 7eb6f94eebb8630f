"""The durable record of a run's transitions: an SQLite database in WAL mode, one row per applied
step.

The model node appends each transition *before* it publishes the update (the acknowledgement), in
its own committed transaction, so a SIGKILL loses nothing acknowledged: a restarted model replays
the record and asks the gridworld only for what came after. WAL with synchronous=NORMAL survives
the death of the process (the OS holds the written pages); only a power loss can take the last
commits. Readers (a results script, `sqlite3`) may open it while the run goes on."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np

from dataclasses import dataclass

from eg_ros.core.world import Transition

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS transitions (
    step INTEGER PRIMARY KEY, state INTEGER NOT NULL, action INTEGER NOT NULL,
    next_state INTEGER NOT NULL,
    reset_to INTEGER NOT NULL, try_outs TEXT NOT NULL DEFAULT '');
"""
#: Every read of the transitions, in the order of Step's fields.
SELECT_TRANSITIONS = "SELECT step, state, action, next_state, reset_to, try_outs FROM transitions"


@dataclass(frozen=True)
class Step(Transition):
    """An executed step as the graph carries it: the transition, and the next states of the
    executed action's try-outs from its state when the model learns those (update 'try_outs';
    empty: it learns the transition)."""

    try_outs: tuple[int, ...] = ()

    @classmethod
    def of(cls, transition: Transition, try_outs=()) -> "Step":
        return cls(
            transition.step,
            transition.state,
            transition.action,
            transition.next_state,
            transition.reset_to,
            tuple(int(s) for s in try_outs),
        )

    def fits(self, n_states: int, n_actions: int) -> bool:
        """Whether a model of ``n_states`` states and ``n_actions`` actions can learn this step."""
        states = (self.state, self.next_state, *self.try_outs)
        return max(states) < n_states and 0 <= self.action < n_actions

    @property
    def learnt(self) -> tuple[int, ...] | None:
        """What the model learns besides the transition: the try-outs, or None (the transition
        itself)."""
        return self.try_outs or None


def _step_of(row) -> Step:
    *fields, try_outs = row
    return Step(*map(int, fields), tuple(int(s) for s in try_outs.split()))


class RecordError(ValueError):
    """A record that does not belong to this run or has a hole."""


def check_executed(step: int, count: int) -> None:
    """IndexError unless ``step`` is one of the ``count`` steps executed so far (0..count - 1)."""
    if not 0 <= step < count:
        raise IndexError(f"step {step} not executed (steps 0..{count - 1})")


class TransitionRecord:
    """Append-only, crash-safe record of the transitions applied, keyed by step (0, 1, 2, ...)."""

    def __init__(self, path: str | Path, identity: dict):
        """Open or create the record at ``path``; ``identity`` (world, alpha, support, ...) must
        match the one it was created with, so a record is never replayed into another run's model.
        """
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(SCHEMA)
        columns = [row[1] for row in self._db.execute("PRAGMA table_info(transitions)")]
        if "try_outs" not in columns:  # a record written before try-outs were recorded
            self._db.execute(
                "ALTER TABLE transitions ADD COLUMN try_outs TEXT NOT NULL DEFAULT ''"
            )
        stored = self._db.execute("SELECT value FROM meta WHERE key = 'identity'").fetchone()
        if stored is None:
            self._db.execute(
                "INSERT INTO meta VALUES ('identity', ?)", (json.dumps(identity, sort_keys=True),)
            )
        elif json.loads(stored[0]) != json.loads(json.dumps(identity)):
            raise RecordError(
                f"record {self.path} belongs to another run ({stored[0]}), not {identity}; "
                "give this run its own record path"
            )
        self.count = self._check_contiguous()

    def _check_contiguous(self) -> int:
        count, last = self._db.execute("SELECT COUNT(*), MAX(step) FROM transitions").fetchone()
        if count and last != count - 1:
            raise RecordError(
                f"record {self.path} has {count} transitions but its last step is {last}: "
                "steps are missing"
            )
        return int(count)

    def append(self, transition: Transition) -> None:
        """Commit one transition (with its try-outs, for a Step); its step must be the next one
        (the record never holds a step twice)."""
        if transition.step != self.count:
            raise RecordError(
                f"record {self.path} holds steps 0..{self.count - 1}; cannot append step "
                f"{transition.step}"
            )
        try_outs = " ".join(map(str, getattr(transition, "try_outs", ())))
        self._db.execute(
            "INSERT INTO transitions VALUES (?, ?, ?, ?, ?, ?)",
            (
                transition.step,
                transition.state,
                transition.action,
                transition.next_state,
                transition.reset_to,
                try_outs,
            ),
        )
        self.count += 1

    def transitions(self) -> list[Step]:
        return self[0:self.count]

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, index):
        """Step ``index`` as a Step, or a list of them for a slice, read from the file (so a long
        run's history costs no memory)."""
        if isinstance(index, slice):
            first, stop, stride = index.indices(self.count)
            rows = self._db.execute(
                f"{SELECT_TRANSITIONS} WHERE step >= ? AND step < ? ORDER BY step", (first, stop)
            ).fetchall()
            return [_step_of(row) for row in rows][::stride]
        check_executed(index, self.count)
        row = self._db.execute(f"{SELECT_TRANSITIONS} WHERE step = ?", (int(index),)).fetchone()
        return _step_of(row)

    def close(self) -> None:
        self._db.close()


def read_transitions(path: str | Path) -> list[tuple[int, int, int, int, int]]:
    """(step, state, action, next_state, reset_to) rows of a record, read-only (the run may still
    write)."""
    with sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True) as db:
        return [
            tuple(map(int, row))
            for row in db.execute(
                "SELECT step, state, action, next_state, reset_to FROM transitions ORDER BY step"
            )
        ]


def read_try_outs(path: str | Path) -> list[tuple[int, ...]]:
    """The try-outs the model learnt at every step of a record, in step order (empty where it
    learnt the transition), read-only."""
    with sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True) as db:
        return [
            tuple(int(s) for s in row[0].split())
            for row in db.execute("SELECT try_outs FROM transitions ORDER BY step")
        ]


class TransitionLog:
    """The executed steps in memory, with no Python object per step: 48 bytes a step and 4 a
    try-out (a 50,000-step run with 10 try-outs a step holds 4.3 MiB). Indexing returns a Step,
    slicing a list of them."""

    def __init__(self, transitions: list[Transition] = ()) -> None:
        # state, action, next state, reset target, and where its try-outs lie in _try_outs.
        self._rows = np.zeros((max(1024, 2 * len(transitions)), 6), dtype=np.int64)
        self._try_outs = np.zeros(1024, dtype=np.int32)
        self._count = self._stored = 0
        for transition in transitions:
            self.append(transition)

    def __len__(self) -> int:
        return self._count

    def append(self, transition: Transition) -> None:
        if transition.step != self._count:
            raise RecordError(f"step {transition.step} appended after {self._count} steps")
        if self._count == len(self._rows):
            self._rows = np.concatenate([self._rows, np.zeros_like(self._rows)])
        try_outs = getattr(transition, "try_outs", ())
        while self._stored + len(try_outs) > len(self._try_outs):
            self._try_outs = np.concatenate([self._try_outs, np.zeros_like(self._try_outs)])
        self._try_outs[self._stored:self._stored + len(try_outs)] = try_outs
        self._rows[self._count] = (
            transition.state,
            transition.action,
            transition.next_state,
            transition.reset_to,
            self._stored,
            len(try_outs),
        )
        self._stored += len(try_outs)
        self._count += 1

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[k] for k in range(*index.indices(self._count))]
        check_executed(index, self._count)
        *fields, first, length = map(int, self._rows[index])
        return Step(int(index), *fields, tuple(map(int, self._try_outs[first:first + length])))
