"""The ``bridgelife`` command line.

Each subcommand lives in its own ``cmd_*`` module, which provides
``add_parser(subparsers)`` (its options, and ``func`` to run) and takes
``--config FILE`` (default: the packaged ``paper.toml``), ``--seed`` and
``--json``. Errors in the input end the program with exit code 2 and one line
on stderr naming the bad value, never a traceback; Ctrl-C ends it with exit
code 130 and one line; an unexpected error gives one line and exit code 1
(``-vv`` shows its traceback). JSON output is strict (never NaN/Infinity).
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings

from . import (
    cmd_deterioration,
    cmd_doe,
    cmd_life,
    cmd_predict,
    cmd_report,
    cmd_simulate,
    cmd_train,
)

__all__ = ["main", "build_parser", "COMMANDS"]

log = logging.getLogger("bridgelife")

#: Modules with an ``add_parser(subparsers)``; a new command is one more entry.
COMMANDS = (cmd_simulate, cmd_deterioration, cmd_doe, cmd_train, cmd_predict, cmd_life, cmd_report)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (exit code 2)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="bridgelife",
        description="Corrosion-fatigue life of steel bridges under dynamic truck loads "
        "(Zhang & Yuan 2014).",
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    text = " ".join(str(message).split())
    print(f"bridgelife: warning: {text} ({category.__name__})", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    from ._interrupt import exit_interrupted, install_run_handler, interrupted, restore_run_handler

    previous = install_run_handler()
    try:
        code = _main(argv)
        # a Ctrl-C that Python swallowed (raised in a destructor or a callback) still ends
        # the command as interrupted, never with its ordinary exit code (130: the command
        # has said so itself, e.g. the DOE's "N finished runs are stored")
        return exit_interrupted() if interrupted() and code != 130 else code
    except KeyboardInterrupt:
        return exit_interrupted()
    except BrokenPipeError:  # e.g. `bridgelife ... | head`
        return 0
    except Exception:
        if interrupted():  # a KeyboardInterrupt that a library re-raised as something else
            return exit_interrupted()
        raise
    finally:
        restore_run_handler(previous)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2, one line already printed)
        return int(e.code or 0)
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
        format="%(levelname)s %(name)s: %(message)s",
    )
    with warnings.catch_warnings():
        warnings.showwarning = _one_line_warning
        try:
            import physics.errors  # noqa: F401 - the first heavy import (numpy), inside the try

            return args.func(args)
        except (KeyboardInterrupt, BrokenPipeError):
            raise
        except Exception as e:
            return _report(e, args.verbose)


def _report(e: Exception, verbose: int) -> int:
    """One line for an exception that ends a command; its exit code."""
    from ._interrupt import exit_interrupted, interrupted

    if interrupted():
        return exit_interrupted()
    errors = sys.modules.get("physics.errors")
    if errors is not None and isinstance(e, errors.BridgeLifeError):
        print(f"bridgelife: error: {_one_line(e)}", file=sys.stderr)
        return 2
    if isinstance(e, MemoryError):
        print(
            "bridgelife: error: out of memory; ask for less (a smaller --batch, --n or mesh)",
            file=sys.stderr,
        )
        return 2
    if verbose >= 2:
        raise e
    print(
        f"bridgelife: internal error: {type(e).__name__}: {_one_line(e)} "
        "(a bug: please report it; -vv shows the traceback)",
        file=sys.stderr,
    )
    return 1


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
