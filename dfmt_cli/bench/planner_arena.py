"""`dfmt bench … --planner-arena FILE.db`: the runs as the SQLite database OMPL's benchmark
tools write and Planner Arena (plannerarena.org) reads.

The tables and columns are those of OMPL's `ompl_benchmark_statistics.py`:

- `experiments` (id, name, totaltime, timelimit, memorylimit, runcount, version, hostname,
  cpuinfo, date, seed, setup): one row, the bench; no memory limit (0), the time limit is the
  longest of `--time-limits` (0 without); `setup` holds
  the problem (as a problem file's mapping) and the bench configuration as JSON;
- `plannerConfigs` (id, name, settings): one per (variant, cache, N), named
  `control_<variant>_N<N>` (Planner Arena drops the `control_` prefix), an anytime solve's
  per budget, `control_<variant>+anytime_T<seconds>`; settings as "key = value;" pairs;
- `runs` (id, experimentid, plannerid, then one typed column per property): `time` (s, the
  whole solve), `memory` (MB, peak RSS), `solved`, `approximate_solution` (never: dfmt reports
  exact solutions or none), `status` (OMPL's PlannerStatus: Exact solution, Timeout for "no
  path", Crash), `best_cost` (NULL without a solution), `solution_duration`,
  `control_energy`, the phase times, counts, seed, N and r;
- `enums` (name, value, description) with OMPL's status names; `progress` (runid, time),
  empty: dfmt's planners report one solution, not an anytime series.
"""

from __future__ import annotations

import json
import platform
import sqlite3
from pathlib import Path
from typing import Any

from ..files import atomic_write, plain
from ..provenance import cpu_model, provenance
from ..version import __version__
from ..world.problem import Problem
from ..world.spec import problem_to_dict
from .monte_carlo import ANYTIME, PHASES, BenchConfig

# ompl::base::PlannerStatus, in its enum order
STATUS = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
          "Approximate solution", "Exact solution", "Crash", "Abort", "Infeasible")
EXACT, TIMEOUT, CRASH = STATUS.index("Exact solution"), STATUS.index("Timeout"), STATUS.index(
    "Crash")
# (runs column, SQL type, runs.csv column or None for a derived value)
RUN_COLUMNS = [("time", "REAL", "time_total"), ("memory", "REAL", "peak_memory_mb"),
               ("solved", "BOOLEAN", None), ("approximate_solution", "BOOLEAN", None),
               ("status", "ENUM", None), ("best_cost", "REAL", "cost"),
               ("solution_duration", "REAL", "duration"),
               ("control_energy", "REAL", "control_energy"),
               *((f"time_{p}", "REAL", f"time_{p}") for p in PHASES),
               ("samples", "INTEGER", "N"), ("samples_used", "INTEGER", "samples_used"),
               ("cost_threshold", "REAL", "cost_threshold"),
               ("cost_evaluations", "INTEGER", "cost_evaluations"),
               ("collision_checks", "INTEGER", "collision_checks"),
               ("nodes_expanded", "INTEGER", "nodes_expanded"), ("seed", "INTEGER", "seed")]

_SCHEMA = """
CREATE TABLE experiments (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512),
    totaltime REAL, timelimit REAL, memorylimit REAL, runcount INTEGER, version VARCHAR(128),
    hostname VARCHAR(1024), cpuinfo TEXT, date DATETIME, seed INTEGER, setup TEXT);
CREATE TABLE plannerConfigs (id INTEGER PRIMARY KEY AUTOINCREMENT,
    name VARCHAR(512) NOT NULL, settings TEXT);
CREATE TABLE enums (name VARCHAR(512), value INTEGER, description TEXT,
    PRIMARY KEY (name, value));
CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER,
    plannerid INTEGER, {columns},
    FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
    FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE progress (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
    FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
"""


def _number(value: Any) -> float | None:
    """A runs.csv cell as a number, None (SQL NULL) where it is empty or not finite."""
    if value in ("", None):
        return None
    number = float(value)
    return number if number == number and abs(number) != float("inf") else None


def _status(row: dict[str, Any]) -> int:
    if str(row["error"]).startswith("crashed"):
        return CRASH
    return EXACT if str(row["success"]) == "True" else TIMEOUT


def _settings(problem: Problem, row: dict[str, Any]) -> str:
    given = {k: float(row[k]) for k in ("k0", "time_limit") if row.get(k, "") != ""}
    record = {**problem.with_planner(algorithm=row["algorithm"], connection=row["connection"],
                                     samples=int(row["N"]), **given).planner.record(),
              "cache": bool(row["cache"])}
    return "".join(f"{key} = {value};" for key, value in record.items())


def write_planner_arena(path: Path, problem: Problem, cfg: BenchConfig, rows: list[dict],
                        wall_seconds: float) -> None:
    """Write the bench's runs as an OMPL benchmark database at `path`, atomically."""
    made = provenance()
    setup = json.dumps(plain({"problem": problem_to_dict(problem), "source": problem.source,
                              "bench": {"samples": list(cfg.samples), "runs": cfg.runs,
                                        "variants": list(cfg.variants), "cache": cfg.cache,
                                        "workers": cfg.workers, "seed": cfg.seed,
                                        "k0s": list(cfg.k0s),
                                        "time_limits": list(cfg.time_limits or ())},
                              "created": made}), indent=1)

    def write(tmp: Path) -> None:
        tmp.unlink()  # sqlite starts an empty database at a path that does not exist
        with sqlite3.connect(tmp) as db:
            columns = ", ".join(f"{name} {kind}" for name, kind, _ in RUN_COLUMNS)
            db.executescript(_SCHEMA.format(columns=columns))
            db.executemany("INSERT INTO enums VALUES (?, ?, ?)",
                           [("status", i, text) for i, text in enumerate(STATUS)])
            exp = db.execute(
                "INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, "
                "version, hostname, cpuinfo, date, seed, setup) VALUES "
                "(?, ?, ?, 0, ?, ?, ?, ?, ?, ?, ?)",
                (problem.name, wall_seconds, max(cfg.time_limits or (0,)), cfg.runs,
                 f"dfmt {__version__}", platform.node(), cpu_model(), made["date"], cfg.seed,
                 setup)).lastrowid
            planners: dict[str, int] = {}
            names = ", ".join(name for name, _, _ in RUN_COLUMNS)
            insert = (f"INSERT INTO runs (experimentid, plannerid, {names}) VALUES "
                      f"({', '.join('?' * (len(RUN_COLUMNS) + 2))})")
            for row in rows:
                # an anytime solve's N is where it got to: its configuration is its budget
                name = f"control_{row['variant']}_" + (
                    f"T{row['time_limit']:g}" if ANYTIME in row["variant"] else f"N{row['N']}")
                if name not in planners:
                    planners[name] = db.execute(
                        "INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)",
                        (name, _settings(problem, row))).lastrowid
                status = _status(row)
                derived = {"solved": int(status == EXACT), "approximate_solution": 0,
                           "status": status}
                values = [derived[name_] if source is None else _number(row[source])
                          for name_, _, source in RUN_COLUMNS]
                db.execute(insert, (exp, planners[name], *values))
        db.close()

    atomic_write(path, write)
