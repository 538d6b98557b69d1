"""The planner settings, declared once.

Each field of `PlannerConfig` is one declaration (`setting(...)`): its default, its validator,
its one-line doc, the commands that offer it as an option and any older names it is still read
under. Everything else derives from these declarations: the `planner:` keys of a problem file
with their validation and "did you mean" hints, the command-line options of `dfmt solve`,
`dfmt cache build` and `dfmt bench` (cli.py), the `planner` record in trajectory.json and in
bench summaries, and the table in problems/README.md (`markdown_table`, compared by a test).
Adding a setting is one field here with its validator and doc line.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from ..errors import DfmtError
from ..values import choice, integer, is_number, kind, mapping, non_negative, positive
from ..values import suggest as _suggest

ALGORITHMS = ("dfmt", "dprm", "bdfmt")
TERMINATIONS = ("best", "first")  # when bdfmt stops
CONNECTIONS = ("optimal", "fixed")
SAMPLERS = ("uniform", "halton")
REFINEMENTS = ("none", "shortcut", "optimize")  # what happens to a found path before it is returned
SOLVE, CACHE, BENCH = "solve", "cache build", "bench"


# ---- validators (value, field name) -> canonical value, each with its JSON Schema ------------

Validator = Callable[[object, str], Any]
_POSITIVE = {"type": "number", "exclusiveMinimum": 0}


def _rule(parse: Validator, schema: dict[str, Any]) -> Validator:
    """`parse` with the JSON Schema of the values it accepts attached (problems/schema.json is
    generated from these; a test checks that loader and schema agree)."""
    parse.schema = schema  # type: ignore[attr-defined]
    return parse


def _one_of(choices: tuple[str, ...]) -> Validator:
    return _rule(lambda value, where: choice(value, where, choices), {"enum": list(choices)})


_samples = _rule(lambda value, where: integer(value, where, minimum=2),
                 {"type": "integer", "minimum": 2})
_seed = _rule(lambda value, where: integer(value, where, minimum=0),
              {"type": "integer", "minimum": 0})
_non_negative = _rule(lambda value, where: non_negative(value, where),
                      {"type": "number", "minimum": 0})
_optional_positive = _rule(lambda value, where: None if value is None else positive(value, where),
                           {"anyOf": [{"type": "null"}, _POSITIVE]})

# The time range dfmt supports (README, "Limits"): G(τ) grows like τ^(2ν−1), which must stay
# inside float64's range with room for products of it.
TIME_RANGE = (1e-6, 1e6)
_TIME = {"type": "number", "minimum": TIME_RANGE[0], "maximum": TIME_RANGE[1]}


def _parse_time(value: object, where: str) -> float:
    result = positive(value, where)
    lo, hi = TIME_RANGE
    if not lo <= result <= hi:
        raise DfmtError(f"is {result:.3g}, outside the supported {lo:g} … {hi:g} (choose the "
                        f"time unit so that connections take neither far less nor far more)",
                        field=where)
    return result


_time = _rule(_parse_time, _TIME)


def _parse_cost_threshold(value: object, where: str) -> float | str | None:
    if value is None or value == "theorem":
        return value  # type: ignore[return-value]
    if isinstance(value, str) or not is_number(value):
        raise DfmtError(f"must be null, 'theorem' or a positive number, got {kind(value)}"
                        f"{_suggest(value, ['theorem'])}", field=where)
    return _parse_time(value, where)  # c* < r bounds τ*, so r is a time too


# A time limit is a planning budget in seconds: at least a millisecond (less cannot plan
# anything), at most a week (a typo guard; nothing is sized from it).
TIME_LIMIT_RANGE = (1e-3, 604_800.0)


def _parse_time_limit(value: object, where: str) -> float | None:
    if value is None:
        return None
    result = positive(value, where)
    lo, hi = TIME_LIMIT_RANGE
    if not lo <= result <= hi:
        raise DfmtError(f"is {result:g} seconds, outside the supported {lo:g} … {hi:g}",
                        field=where)
    return result


_time_limit = _rule(_parse_time_limit, {"anyOf": [{"type": "null"}, {
    "type": "number", "minimum": TIME_LIMIT_RANGE[0], "maximum": TIME_LIMIT_RANGE[1]}]})


_cost_threshold = _rule(_parse_cost_threshold,
                        {"anyOf": [{"type": "null"}, {"const": "theorem"}, _TIME]})


def _cost_threshold_text(text: str) -> float | str | None:
    """The command line's spelling: a number, 'theorem', or 'default' (or 'calibrated') for
    the calibrated default (null in a file)."""
    if text in ("default", "calibrated"):
        return None
    try:
        return float(text)
    except ValueError:
        return text  # the validator names what is wrong with it


# ---- the declaration --------------------------------------------------------------------------

@dataclass(frozen=True)
class Setting:
    """One planner setting: the metadata of a `PlannerConfig` field."""

    name: str
    default: Any
    parse: Callable[[object, str], Any]
    doc: str
    kind: str  # how the problems/README table describes the type
    commands: tuple[str, ...]
    option_type: type  # how the command line reads the option's text before `parse`
    metavar: str
    aliases: tuple[str, ...] = ()  # older YAML keys and option names, still accepted
    short: str | None = None
    from_text: Callable[[str], object] | None = None  # the option's text → `parse`'s input
    choices: tuple[str, ...] | None = None  # an enumerated setting's values

    @property
    def long_options(self) -> tuple[str, ...]:
        return tuple("--" + n.replace("_", "-") for n in (self.name, *self.aliases))

    @property
    def option_names(self) -> tuple[str, ...]:
        return (*self.long_options, self.short) if self.short else self.long_options

    @property
    def help(self) -> str:
        """The doc line as command-line help (no markdown)."""
        return self.doc.replace("`", "")

    @property
    def option(self) -> str:
        """How errors name the option: "--samples", "--cost-threshold/--radius"."""
        return "/".join(self.long_options)

    @property
    def schema(self) -> dict[str, Any]:
        """The JSON Schema of the setting's values in a problem file, with its doc."""
        return {**self.parse.schema, "description": self.help,  # type: ignore[attr-defined]
                "default": self.default}

    @property
    def shown_default(self) -> str:
        """The default as `--help` shows it: the problem file's value, else the setting's."""
        return f"the problem file's, else {'automatic' if self.default is None else self.default}"


def setting(default: Any, parse: Callable[[object, str], Any], doc: str, *, kind: str,
            commands: tuple[str, ...] = (SOLVE, BENCH), option_type: type = str,
            metavar: str = "VALUE", aliases: tuple[str, ...] = (), short: str | None = None,
            from_text: Callable[[str], object] | None = None,
            choices: tuple[str, ...] | None = None) -> Any:
    """A `PlannerConfig` field with its declaration attached (see the module docstring);
    `choices` makes it enumerated: `parse` accepts those values, the options offer them."""
    if choices is not None:
        parse = _one_of(choices)
        kind = " \\| ".join(f"`{c}`" for c in choices)
    info = dict(parse=parse, doc=doc, kind=kind, commands=commands, option_type=option_type,
                metavar=metavar, aliases=aliases, short=short, from_text=from_text,
                choices=choices)
    return field(default=default, metadata={"setting": info})


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (every field is declared with its validator and doc, see `SETTINGS`).

    Construction validates every field, so `PlannerConfig(samples=1)` raises `DfmtError`
    naming `planner.samples`.

    Parameters
    ----------
    algorithm, connection, tau, samples, eta, cost_threshold, k0, seed, sampler,
    collision_resolution, refine, time_limit
        As in a problem file's ``planner:`` block (problems/README.md lists each with its
        default and constraints).

    Examples
    --------
    >>> from dfmt_cli import PlannerConfig
    >>> PlannerConfig(samples=4000, algorithm="dprm").with_overrides(seed=3).record()["seed"]
    3
    """

    algorithm: str = setting(
        "dfmt", None, "DFMT*, DPRM* or BDFMT* (bidirectional DFMT*)", kind="",
        commands=(SOLVE,), choices=ALGORITHMS)
    termination: str = setting(
        "best", None,
        "when `bdfmt` stops: `best` returns the cheapest meeting of its forward and backward "
        "trees once no cheaper one can exist (without obstacles the Near graph's shortest "
        "path); `first` returns the first meeting (no cost guarantee). Ignored by `dfmt` and "
        "`dprm`", kind="", commands=(SOLVE, BENCH), choices=TERMINATIONS)
    connection: str = setting(
        "optimal", None,
        "`optimal`: each edge uses its optimal arrival time τ*; `fixed`: every edge uses "
        "arrival time `tau`", kind="", commands=(SOLVE, CACHE), choices=CONNECTIONS)
    tau: float = setting(
        0.5, _time, "arrival time for `connection: fixed`; 1e-6 … 1e6", kind="number",
        commands=(SOLVE, CACHE, BENCH), option_type=float, metavar="SECONDS")
    samples: int = setting(
        2000, _samples, "number of samples N; ≥ 2", kind="integer", commands=(SOLVE, CACHE),
        option_type=int, metavar="N", short="-n")
    eta: float = setting(
        0.5, _non_negative, "the inflation parameter η of the theorem's r_N; ≥ 0",
        kind="number",
        commands=(SOLVE, CACHE, BENCH), option_type=float, metavar="ETA")
    cost_threshold: float | str | None = setting(
        None, _cost_threshold,
        "the cost threshold r: a pair is a Near neighbour when c* < r. `null` = calibrated to a "
        "mean of k0·log N forward neighbours with the theorem's (log N / N)^(1/D̃) scaling; "
        "`theorem` = r_N of Theorem IV.1 exactly; a number = that r (1e-6 … 1e6). On the "
        "command line `default` means `null`; `radius` is its old name",
        kind="`null` \\| `\"theorem\"` \\| number", commands=(SOLVE, CACHE, BENCH),
        metavar="R|theorem|default", aliases=("radius",), from_text=_cost_threshold_text)
    k0: float | None = setting(
        None, _optional_positive,
        "neighbour-count constant of the calibrated threshold; `null` = min(2^D̃·e/D̃, 8), "
        "FMT*'s k-nearest rule in D̃ dimensions capped where more neighbours stopped paying on "
        "the maze (see the top-level README); > 0",
        kind="`null` \\| number", commands=(SOLVE, CACHE, BENCH), option_type=float,
        metavar="K0")
    seed: int = setting(
        0, _seed, "random seed of the sampler; ≥ 0", kind="integer", commands=(SOLVE, CACHE),
        option_type=int, metavar="SEED")
    sampler: str = setting(
        "uniform", None, "how the N samples are drawn from the free state space", kind="",
        commands=(SOLVE, CACHE, BENCH), choices=SAMPLERS)
    collision_resolution: float | None = setting(
        None, _optional_positive,
        "largest position step between collision checks along an edge; `null` = 1/200 of the "
        "workspace diagonal (of `state_bounds` in the position coordinates); > 0",
        kind="`null` \\| number", commands=(SOLVE, BENCH), option_type=float,
        metavar="STEP")
    refine: str = setting(
        "none", None,
        "`none` returns the planner's path as found; `shortcut` then replaces runs of its "
        "segments by direct optimal connections between its own waypoints where they are "
        "cheaper and pass the same collision (and control bound) checks (never costlier; "
        "planning/shortcut.py); `optimize` first moves the path's waypoints after the start (the "
        "last within the goal) off the samples by a feasible descent on the path's cost, "
        "checked at the verification's 10× finer resolution against obstacles grown by 1e-5 "
        "of the workspace diagonal, then shortcuts the result (planning/refinement.py)", kind="",
        commands=(SOLVE, BENCH), choices=REFINEMENTS)
    time_limit: float | None = setting(
        None, _time_limit,
        "planning budget in seconds: plan in batches of growing N on one growing sample set "
        "and return the cheapest path found before the deadline (`samples` is then not used; "
        "without an explicit `cost_threshold` or `k0` the threshold tunes itself, see the "
        "top-level README); `null` = one solve with N = `samples`; 0.001 … 604800",
        kind="`null` \\| number", commands=(SOLVE,), option_type=float, metavar="SECONDS")

    def __post_init__(self) -> None:
        for s in SETTINGS:
            object.__setattr__(self, s.name, s.parse(getattr(self, s.name), f"planner.{s.name}"))

    def with_overrides(self, **changes: object) -> PlannerConfig:
        """A copy with the given fields (or their old names) replaced, validated; None values
        are ignored."""
        return dataclasses.replace(self, **{_KEYS[k].name if k in _KEYS else k: v
                                            for k, v in changes.items() if v is not None})

    def record(self) -> dict[str, Any]:
        """The settings as plain data: what trajectory.json and bench summaries record."""
        return {s.name: getattr(self, s.name) for s in SETTINGS}


SETTINGS: tuple[Setting, ...] = tuple(
    Setting(name=f.name, default=f.default, **f.metadata["setting"])
    for f in fields(PlannerConfig))
BY_NAME = {s.name: s for s in SETTINGS}
_KEYS = {**{s.name: s for s in SETTINGS}, **{a: s for s in SETTINGS for a in s.aliases}}


def settings_for(command: str) -> tuple[Setting, ...]:
    """The settings `dfmt <command>` offers as options, in declaration order."""
    return tuple(s for s in SETTINGS if command in s.commands)


def planner_from_mapping(value: object, where: str = "planner") -> PlannerConfig:
    """The `planner:` mapping of a problem file (None: all defaults), validated key by key."""
    if value is None:
        return PlannerConfig()
    items = mapping(value, where)
    values: dict[str, object] = {}
    for key, item in items.items():
        if key not in _KEYS:
            names = [s.name for s in SETTINGS]
            raise DfmtError(f"is an unknown key{_suggest(str(key), names)} (allowed here: "
                            f"{', '.join(names)})", field=f"{where}.{key}")
        s = _KEYS[key]
        if s.name in values:
            raise DfmtError(f"is given twice, as '{s.name}' and as its old name '{key}'",
                            field=f"{where}.{key}")
        values[s.name] = s.parse(item, f"{where}.{key}")
    return PlannerConfig(**values)


def apply_overrides(config: PlannerConfig, overrides: Mapping[str, object]) -> PlannerConfig:
    """`config` with command-line overrides (by setting name; None = not given), each
    validated under its option's name."""
    changes = {}
    for name, value in overrides.items():
        if value is not None:
            s = BY_NAME[name]
            text = s.from_text(value) if s.from_text and isinstance(value, str) else value
            changes[name] = s.parse(text, s.option)
    return dataclasses.replace(config, **changes)


def markdown_table() -> str:
    """The `planner` table of problems/README.md."""
    lines = ["| key | type | default | meaning and constraints |", "|---|---|---|---|"]
    for s in SETTINGS:
        default = "`null`" if s.default is None else f"`{s.default}`"
        lines.append(f"| `{s.name}` | {s.kind} | {default} | {s.doc} |")
    return "\n".join(lines)
