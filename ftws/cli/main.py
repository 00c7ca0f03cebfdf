"""The ``ftws`` command line (also ``python -m ftws``).

Each subcommand is a module of this package with a ``COMMAND``
(:class:`ftws.cli.common.Command`): a name, a help line, a function that adds
its arguments to its parser and one that runs it and returns the exit
status.  A new subcommand is a new module and one entry in ``COMMANDS``.

Errors never show a traceback: bad arguments give one line
``ftws: error: ...`` on stderr and exit status 2; failures while running
(a file that is not an ftws result, a cache holding other inputs, ...) the
same line and exit status 1.  ``FTWS_DEBUG=1`` re-raises them instead.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import warnings
from pathlib import Path

from ftws._version import __version__
from ftws.cli import curve, design, info, paper, platform, plot, robots, task, view, workspace
from ftws.cli import map as map_command
from ftws.cli.common import ROBOT_HELP, Command, Parser, UsageError, add_link_options, finish_robot, one_line, warn

COMMANDS: list[Command] = [
    curve.COMMAND,
    workspace.COMMAND,
    map_command.COMMAND,
    platform.COMMAND,
    task.COMMAND,
    paper.COMMAND,
    design.COMMAND,
    design.STUDY_COMMAND,
    plot.COMMAND,
    view.COMMAND,
    info.COMMAND,
    robots.COMMAND,
]


def build_parser() -> argparse.ArgumentParser:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = Parser(
        prog="ftws",
        formatter_class=formatter,
        description="Global fault-tolerant workspace maps of robot manipulators.",
        epilog=f"{ROBOT_HELP}\nRun `ftws COMMAND --help` for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"ftws {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for command in COMMANDS:
        p = sub.add_parser(
            command.name,
            aliases=list(command.aliases),
            help=command.help,
            description=command.description or command.help,
            epilog=ROBOT_HELP if command.takes_robot else None,
            formatter_class=formatter,
        )
        command.add_arguments(p)
        if command.takes_robot:
            add_link_options(p)
        p.set_defaults(run=command.run)
    return parser


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    warn(str(message))


def check_input_file(args: argparse.Namespace) -> None:
    """The FILE a command reads exists and is a file: a bad argument (exit status 2), as a missing PATHFILE is."""
    path = getattr(args, "file", None)
    if path is None:
        return
    if not Path(path).exists():
        raise UsageError(f"{args.command}: FILE {path}: no such file")
    if not Path(path).is_file():
        raise UsageError(f"{args.command}: FILE {path} is not a file")


def disk_full(exc: BaseException) -> bool:
    """``exc`` says the disk is full, whether as an OSError errno or in HDF5's own message."""
    if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
        return True
    text = str(exc)
    return isinstance(exc, OSError) and ("errno = 28" in text or "No space left on device" in text)


def main(argv=None) -> int:
    """Run the command line; returns the exit status."""
    debug = bool(os.environ.get("FTWS_DEBUG"))
    try:
        with warnings.catch_warnings():
            # A library warning (a damaged cache file recomputed, say) is one line like our own, also one
            # raised while the arguments are read (a robot file that points to a URDF is loaded then).
            warnings.simplefilter("default")
            warnings.showwarning = _warning_line
            parser = build_parser()
            args = parser.parse_args(argv)
            if args.command is None:
                raise UsageError("choose a command: " + ", ".join(c.name for c in COMMANDS) + " (see `ftws --help`)")
            finish_robot(args)
            check_input_file(args)
            return int(args.run(args) or 0)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    except UsageError as exc:
        print(f"ftws: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ftws: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `ftws info FILE | head`: the reader left; that is not an error of ours.  Point stdout at
        # devnull so the interpreter's final flush does not complain either.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:
        if debug:
            raise
        expected = isinstance(exc, (ValueError, TypeError, OSError, RuntimeError))
        message = (
            str(exc) if expected else f"internal error ({type(exc).__name__}: {exc}); FTWS_DEBUG=1 shows the traceback"
        )
        if disk_full(exc):
            # HDF5 words it as a dump of its internals (time, file descriptor, offsets)
            message = (
                "no space left on the device: the result was not written (an earlier file of the same name is "
                "untouched); free some space or write elsewhere with -o"
            )
        print(f"ftws: error: {one_line(message)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
