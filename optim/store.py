"""The run store: one SQLite file (``store.sqlite`` in the run folder), safe against crashes.

Tables
------
``run``          key/value settings of the run (JSON values): spec, seed, configuration, sessions.
``evaluations``  every evaluated design, committed as it arrives: generation, index in the
                 generation, design vector (unit coordinates, float64 bytes, exact) and parameter
                 values (JSON, the 28 optimised ones by name, decoded once by the evaluation),
                 objectives f1 and f2 (the paper's: eq. 12, eq. 14) and constraint g (NULL where
                 the cost has fewer), all of them as JSON (``objectives``: ``{"F": [...], "G":
                 [...]}``, exact), ``walker`` (every trial of the cost completed inside its speed
                 band), status, cause, time walked, distance, steps, speed, COT per metabolic
                 model, R per joint and mean R, the mechanism measure and its two parts
                 (:func:`optim.evaluate.mechanism_measure`) -- all of the first trial; NULL for
                 runs that did not complete --, every trial's and perturbed run's facts (JSON
                 ``trials``), wall time (s), attempts, session.  A store written before a column
                 existed gets it on opening (NULL in the old rows).
``generations``  one row per finished generation: counts, best values, stall counter, elapsed
                 time, and its split: evaluation (backend), store writes, optimiser (pymoo's
                 selection and variation, stop rule, checkpoint).
``checkpoints``  after every generation, JSON: the stop-rule state, the evaluation count, the
                 elapsed time, the hashes of the population and the algorithm's random generator
                 state.  No algorithm object is stored: a resume replays the run from the stored
                 evaluations (:mod:`optim.search`) and checks that it reproduces this checkpoint.
                 Stores whose checkpoints are pickled algorithms (written before) are refused for a
                 resume (:attr:`Store.legacy_checkpoints`); their evaluations still read.

The database runs in WAL mode with ``synchronous=NORMAL``: every row is committed as it is
written, so a process killed at any moment (even SIGKILL) leaves every committed row intact
(a power cut may lose the last commits, never corrupt the file), and a reader may open the file
while a run writes.
A generation's checkpoint and its ``generations`` row are committed in one transaction.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from pathlib import Path

import numpy as np

from optim.evaluate import JOINTS, MET_MODELS

STORE_NAME = "store.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS run (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS evaluations (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    x_hash TEXT NOT NULL,
    x BLOB NOT NULL,
    params TEXT NOT NULL,
    f1 REAL, f2 REAL, g REAL,
    status TEXT NOT NULL, cause TEXT,
    time_walked REAL, duration REAL, distance REAL, steps INTEGER, speed REAL, strides INTEGER,
    {cot_columns},
    r_ankle REAL, r_knee REAL, r_hip REAL, r_mean REAL,
    mechanism REAL, mechanism_penalty REAL, shape_penalty REAL,
    objectives TEXT, walker INTEGER, trials TEXT,
    wall_s REAL, attempts INTEGER, session INTEGER, created REAL,
    UNIQUE (generation, idx)
);
CREATE INDEX IF NOT EXISTS evaluations_hash ON evaluations (x_hash);
CREATE TABLE IF NOT EXISTS generations (
    generation INTEGER PRIMARY KEY,
    n_eval INTEGER, n_total INTEGER, walkers INTEGER, in_band INTEGER,
    best_cot REAL, best_r REAL, front_size INTEGER, stall INTEGER, elapsed_s REAL,
    eval_s REAL, store_s REAL, optimiser_s REAL, finished REAL
);
CREATE TABLE IF NOT EXISTS checkpoints (generation INTEGER PRIMARY KEY, state TEXT NOT NULL, created REAL);
CREATE TABLE IF NOT EXISTS digests (generation INTEGER PRIMARY KEY, n INTEGER NOT NULL, sha256 TEXT NOT NULL);
""".replace("{cot_columns}", ", ".join(f"cot_{m} REAL" for m in MET_MODELS))

#: the mechanism measure's columns
MECHANISM_COLUMNS = ("mechanism", "mechanism_penalty", "shape_penalty")
#: columns added after the first stores were written (added to those on opening)
ADDED_COLUMNS = {**dict.fromkeys(MECHANISM_COLUMNS, "REAL"), "objectives": "TEXT", "walker": "INTEGER",
                 "trials": "TEXT"}
EVAL_COLUMNS = ("generation", "idx", "x_hash", "x", "params", "f1", "f2", "g", "status", "cause", "time_walked",
                "duration", "distance", "steps", "speed", "strides", *(f"cot_{m}" for m in MET_MODELS),
                *(f"r_{j}" for j in JOINTS), "r_mean", *MECHANISM_COLUMNS, "objectives", "walker", "trials",
                "wall_s", "attempts", "session", "created")

#: SQL condition: every constraint of the evaluation's run is met.  The ``g`` column holds the first
#: constraint only (the paper's single one); ``objectives`` holds them all (``G``), and is NULL in
#: stores written before it, whose runs had that single constraint.
CONSTRAINTS_MET = ("(objectives IS NULL OR NOT EXISTS "
                   "(SELECT 1 FROM json_each(objectives, '$.G') WHERE value > 0))")
#: SQL condition: a walker (every trial completed in the band) that meets every constraint
FEASIBLE_WALKER = f"walker = 1 AND (g IS NULL OR g <= 0) AND {CONSTRAINTS_MET}"


def row_is_feasible_walker(row) -> bool:
    """:data:`FEASIBLE_WALKER` for one stored evaluation row (a mapping of its columns)."""
    if not row["walker"] or (row["g"] is not None and row["g"] > 0):
        return False
    return row["objectives"] is None or all(v <= 0 for v in json.loads(row["objectives"]).get("G", []))

#: the tables every store has (``digests`` is added to a store written before it)
TABLES = ("run", "evaluations", "generations", "checkpoints")
#: the columns of an evaluation that its generation's checksum covers
DIGEST_COLUMNS = ("idx", "x_hash", "x", "params", "f1", "f2", "g", "status", "objectives", "walker", "trials")
#: the name of the lock file a run holds in its folder (:meth:`Store.lock`)
LOCK_NAME = "run.lock"


class StoreError(ValueError):
    """A damaged store (not a database, a table missing, the spec row deleted, a generation's
    evaluations altered) or a folder in use by another run; the message names what is wrong."""


def x_hash(x: np.ndarray) -> str:
    """Hash of a design vector's exact float64 bytes."""
    return hashlib.sha256(np.ascontiguousarray(x, dtype="<f8").tobytes()).hexdigest()[:32]


class Store:
    """A run's SQLite store (see module docstring)."""

    def __init__(self, path: str | Path, lock: bool = False) -> None:
        """Open (or create) the store at ``path`` (a run folder or a ``.sqlite`` file).  With
        ``lock``, the folder's lock file is taken first (:meth:`lock`), before the database is
        touched: a run refused because another one holds the folder reads and writes nothing."""
        path = Path(path)
        if path.is_dir() or path.suffix != ".sqlite":
            path = path / STORE_NAME
        self.path = path
        self._lock = None
        path.parent.mkdir(parents=True, exist_ok=True)
        if lock:
            self.lock()
        existed = path.exists() and path.stat().st_size > 0
        try:
            try:
                self.db = sqlite3.connect(str(path), timeout=60, isolation_level=None)
                self._open(existed)
            except sqlite3.DatabaseError as e:
                raise StoreError(f"{path}: damaged store ({e}); it cannot be read, start a new run "
                                 "in another folder") from None
            self.db.row_factory = sqlite3.Row
            if existed:
                self.verify()
        except BaseException:
            self._unlock()
            raise

    def _open(self, existed: bool) -> None:
        if existed:
            if self.db.execute("PRAGMA quick_check").fetchone()[0] != "ok":
                raise StoreError(f"{self.path}: damaged store (SQLite's integrity check fails)")
            tables = {r[0] for r in self.db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            missing = [t for t in TABLES if t not in tables]
            if missing and tables:
                raise StoreError(f"{self.path}: damaged store: table(s) {missing} missing")
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(_SCHEMA)
        have = {r[1] for r in self.db.execute("PRAGMA table_info(evaluations)")}
        for col, kind in ADDED_COLUMNS.items():
            if col not in have:
                self.db.execute(f"ALTER TABLE evaluations ADD COLUMN {col} {kind}")
        #: the checkpoints are pickled algorithms (a store written before replayed resumes)
        self.legacy_checkpoints = "algorithm" in {r[1] for r in self.db.execute("PRAGMA table_info(checkpoints)")}

    # ---------------------------------------------------------------- integrity
    def digest(self, generation: int) -> tuple[int, str]:
        """``(rows, sha256)`` of the evaluations of ``generation`` (:data:`DIGEST_COLUMNS`, by index)."""
        h = hashlib.sha256()
        rows = self.db.execute(f"SELECT {', '.join(DIGEST_COLUMNS)} FROM evaluations WHERE generation = ? "
                               "ORDER BY idx", (generation,)).fetchall()
        for row in rows:
            h.update(json.dumps([v.hex() if isinstance(v, bytes) else v for v in row]).encode())
        return len(rows), h.hexdigest()

    def verify(self) -> None:
        """The content check on opening: every checkpointed generation's evaluations against their
        checksum; StoreError naming the damage (see also :meth:`check_spec`)."""
        for g, n, sha in self.db.execute("SELECT generation, n, sha256 FROM digests ORDER BY generation"):
            if self.digest(g) != (n, sha):
                raise StoreError(f"{self.path}: damaged store: the evaluations of generation {g} were altered "
                                 f"or deleted since its checkpoint (checksum mismatch)")

    def check_spec(self) -> None:
        """StoreError if the store holds evaluations but not the ``spec`` row (checked before a
        resume: without it the configuration check would be off)."""
        if self.count() and self.get("spec") is None:
            raise StoreError(f"{self.path}: damaged store: the 'spec' row of table 'run' is missing "
                             f"({self.count()} evaluations without the configuration they were run with)")

    def lock(self) -> None:
        """Hold the run folder's lock file (:data:`LOCK_NAME`) until :meth:`close` (or the
        process ends); StoreError if another process holds it."""
        import fcntl
        import os

        if self._lock is not None:
            return
        lock_file = self.path.parent / LOCK_NAME
        f = open(lock_file, "a+")  # noqa: SIM115 -- held until close
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            who = f.read().strip() or "another process"
            f.close()
            raise StoreError(f"{self.path.parent}: the folder is in use by another run ({who} holds the lock "
                             f"{lock_file}); wait for it to end or use another out folder") from None
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()}\n")
        f.flush()
        self._lock = f

    def _unlock(self) -> None:
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def close(self) -> None:
        self.db.close()
        self._unlock()

    # ---------------------------------------------------------------- run settings
    def set(self, key: str, value) -> None:
        self.db.execute("INSERT OR REPLACE INTO run (key, value) VALUES (?, ?)", (key, json.dumps(value)))

    def get(self, key: str, default=None):
        row = self.db.execute("SELECT value FROM run WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    # ---------------------------------------------------------------- evaluations
    def add_evaluation(self, generation: int, idx: int, x: np.ndarray, rec: dict, session: int = 0) -> None:
        """Insert one evaluation record (:func:`optim.problem.record`; ignored if this
        (generation, idx) is already stored)."""
        m = rec["metrics"]
        cot, r = m.get("cot") or {}, m.get("r") or {}
        F, G = [float(v) for v in rec["F"]], [float(v) for v in rec["G"]]
        row = (generation, idx, x_hash(x), np.ascontiguousarray(x, dtype="<f8").tobytes(),
               json.dumps(rec.get("values") or {}), F[0], F[1] if len(F) > 1 else None, G[0] if G else None,
               m["status"], m["cause"], m["time_walked"], m["duration"], m["distance"], m["steps"],
               m["speed"], m.get("strides", 0), *(cot.get(k) for k in MET_MODELS), *(r.get(j) for j in JOINTS),
               m.get("r_mean"), *(m.get(c) for c in MECHANISM_COLUMNS), json.dumps({"F": F, "G": G}),
               None if rec.get("walker") is None else int(bool(rec["walker"])),
               json.dumps({"trials": rec.get("trials", []), "perturbed": rec.get("perturbed", [])}),
               rec.get("wall_s"), rec.get("attempts", 1), session, time.time())
        self.db.execute(f"INSERT OR IGNORE INTO evaluations ({', '.join(EVAL_COLUMNS)}) "
                        f"VALUES ({', '.join('?' * len(EVAL_COLUMNS))})", row)

    def evaluations(self, where: str = "", args: tuple = ()) -> list[sqlite3.Row]:
        sql = "SELECT * FROM evaluations" + (f" WHERE {where}" if where else "") + " ORDER BY generation, idx"
        return self.db.execute(sql, args).fetchall()

    def cached(self) -> dict[tuple[int, str], dict]:
        """``{(generation, x_hash): record}`` of every stored evaluation (for a resume)."""
        out = {}
        for row in self.evaluations():
            out[(row["generation"], row["x_hash"])] = row_to_record(row)
        return out

    def count(self) -> int:
        return self.db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]

    # ---------------------------------------------------------------- generations and checkpoints
    def checkpoint(self, generation: int, state: dict, summary: dict) -> None:
        """The generation's checkpoint (JSON ``state``) and summary row, in one transaction."""
        cols = ("generation", "n_eval", "n_total", "walkers", "in_band", "best_cot", "best_r", "front_size", "stall",
                "elapsed_s", "eval_s", "store_s", "optimiser_s", "finished")
        vals = (generation, *(summary.get(c) for c in cols[1:-1]), time.time())
        self.db.execute("BEGIN IMMEDIATE")
        try:
            self.db.execute(f"INSERT OR REPLACE INTO generations ({', '.join(cols)}) VALUES "
                            f"({', '.join('?' * len(cols))})", vals)
            self.db.execute("INSERT OR REPLACE INTO checkpoints (generation, state, created) VALUES (?, ?, ?)",
                            (generation, json.dumps(state), time.time()))
            self.db.execute("INSERT OR REPLACE INTO digests (generation, n, sha256) VALUES (?, ?, ?)",
                            (generation, *self.digest(generation)))
            self.db.execute("DELETE FROM checkpoints WHERE generation < ?", (generation - 2,))
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise

    def last_checkpoint(self) -> tuple[int, dict] | None:
        """``(generation, state)`` of the newest checkpoint, or None."""
        row = self.db.execute("SELECT generation, state FROM checkpoints ORDER BY generation DESC LIMIT 1").fetchone()
        if row is None:
            return None
        try:
            state = json.loads(row["state"])
        except (ValueError, RecursionError):
            state = None
        if not isinstance(state, dict):
            raise StoreError(f"{self.path}: damaged store: the checkpoint of generation {row['generation']} "
                             "is not a JSON object")
        return row["generation"], state

    def generations(self) -> list[sqlite3.Row]:
        return self.db.execute("SELECT * FROM generations ORDER BY generation").fetchall()


def row_to_record(row: sqlite3.Row) -> dict:
    """An ``evaluations`` row back as the record :func:`optim.problem.evaluate_point` returns."""
    metrics = {
        "status": row["status"], "cause": row["cause"], "time_walked": row["time_walked"],
        "duration": row["duration"], "distance": row["distance"], "steps": row["steps"], "speed": row["speed"],
        "cot": {m: row[f"cot_{m}"] for m in MET_MODELS}, "r": {j: row[f"r_{j}"] for j in JOINTS},
        "r_mean": row["r_mean"], "strides": row["strides"], **{c: row[c] for c in MECHANISM_COLUMNS},
    }
    if row["objectives"] is not None:
        fg = json.loads(row["objectives"])
        F, G = np.array(fg["F"], float), np.array(fg["G"], float)
    else:  # a row stored before the objectives column: the paper's two objectives and constraint
        F, G = np.array([row["f1"], row["f2"]]), np.array([row["g"]])
    trials = json.loads(row["trials"]) if row["trials"] else {}
    return {"F": F, "G": G, "metrics": metrics, "trials": trials.get("trials", []),
            "perturbed": trials.get("perturbed", []), "walker": None if row["walker"] is None else bool(row["walker"]),
            "values": json.loads(row["params"]), "wall_s": row["wall_s"], "attempts": row["attempts"]}


def rows_as_dicts(rows) -> list[dict]:
    return [{k: row[k] for k in row.keys() if k != "x"} for row in rows]
