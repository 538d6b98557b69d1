"""How a `dfmt` command is wired (cli.py declares the commands and their options): its help
from the docstring with an example at the end, -q/--quiet and --json (display.configure), and
the project's errors as one readable line with exit code 2."""

from __future__ import annotations

import enum
import functools
import inspect
import os
import signal
import sys
import warnings
from collections.abc import Callable
from typing import Any

import typer
from rich.markup import escape

from . import crash, display
from .errors import DfmtError
from .pages import small_pages
from .version import __version__


def command_process() -> None:
    """Make this process the command's: numpy's huge-page advice off (pages.py), and SIGTERM
    unwinding like Ctrl-C (temporaries, locks and bench caches are removed on the way)."""
    small_pages()
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))


def run_command_line(app: Callable[[], Any]) -> None:
    """The `dfmt` command run in this process: `command_process`, then `run_and_exit`."""
    command_process()
    run_and_exit(app)


def run_and_exit(app: Callable[[], Any]) -> None:
    """Run the typer app and end the process with its exit code, skipping the interpreter's
    teardown: unloading numba, scipy and matplotlib takes 0.3–0.6 s after the last line is
    printed, and nothing is left to do by then (every file is written and renamed, every lock
    released and every pool shut down inside the commands' own `with` blocks)."""
    os._exit(run(app))


def run(app: Callable[[], Any]) -> int:
    """Run the typer app; its exit code, once everything it printed is flushed."""
    try:
        app()
        code: object = 0
    except SystemExit as exc:
        code = exc.code
    except KeyboardInterrupt:
        code = 130
    if isinstance(code, str):
        print(code, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    return code if isinstance(code, int) else 0 if code is None else 1


def show_version(value: bool) -> None:
    """The --version option's callback."""
    if value:
        print(f"dfmt {__version__}")
        raise typer.Exit()


def user_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the project's own errors (and file-system refusals) into one readable line on
    stderr and exit code 2, and anything else into one line, a saved traceback and exit code
    3 (crash.py). Warnings are recorded, never printed."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        code = 2
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                return func(*args, **kwargs)
            except (typer.Exit, typer.Abort):
                raise
            except DfmtError as exc:
                message = str(exc)
            except OSError as exc:  # e.g. an output directory that cannot be written
                where = f"{exc.filename}: " if exc.filename else ""
                message = f"{where}{exc.strerror or exc}"
            except Exception as exc:  # the last resort: exit 1 must keep meaning "no path"
                message, code = crash.describe(exc, crash.write_report(exc, caught)), 3
        display.error(message)
        raise typer.Exit(code=code)

    return wrapper


def add_options(func: Callable[..., Any], params: list[inspect.Parameter],
                 call: Callable[..., Any]) -> Callable[..., Any]:
    """`func` with the keyword options `params` added to what typer sees; `call(taken, args,
    kwargs)` runs it with those options' values taken out of kwargs."""
    # eval_str: the annotations as types, since typer resolves them in this module, not func's
    own = [p for p in inspect.signature(func, eval_str=True).parameters.values()
           if p.name != "overrides"]

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        return call({p.name: kwargs.pop(p.name) for p in params}, args, kwargs)

    wrapper.__signature__ = inspect.Signature(own + params)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in own + params}
    del wrapper.__wrapped__  # typer must read the new signature, not the original's
    return wrapper


def choices(name: str, values: tuple[str, ...]) -> type[enum.StrEnum]:
    """An enumerated option's type: typer offers (and checks) exactly these values, and the
    command receives them as plain strings (StrEnum members are str)."""
    return enum.StrEnum(name, {value: value for value in values})  # type: ignore[return-value]


def keyword(name: str, annotation: Any, option: Any) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=annotation,
                             default=option)


def command(group: typer.Typer, name: str, example: str
            ) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register `dfmt <name>`: the docstring as its help, `example` at the end of it,
    -q/--quiet and --json (display.configure), and DfmtError as one line and exit code 2."""

    def decorate(func: Callable[..., Any]) -> Callable[..., Any]:
        params = [keyword("quiet", bool, typer.Option(False, "--quiet", "-q",
                                                       help="Print nothing but errors.")),
                  keyword("json_summary", bool, typer.Option(
                      False, "--json", help="Print the summary as one JSON object on stdout "
                                            "(for scripts) instead of the tables."))]

        def call(taken: dict[str, bool], args: Any, kwargs: Any) -> Any:
            display.configure(quiet=taken["quiet"], as_json=taken["json_summary"])
            return func(*args, **kwargs)

        doc = inspect.cleandoc(func.__doc__ or "")  # paragraphs as one line each for Rich
        text = "\n\n".join(" ".join(p.split()) for p in doc.split("\n\n"))
        wrapped = user_errors(add_options(func, params, call))
        group.command(name, help=escape(text), epilog=escape(f"Example: {example}"))(wrapped)
        return wrapped

    return decorate
