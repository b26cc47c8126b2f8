"""The ``damperlab`` command.

Each sub-command lives in its own module of this package and exposes

* ``HELP``: a one-line description,
* ``add_arguments(parser)``: declares its options,
* ``run(args) -> int``: does the work and returns the exit code.

Modules import heavy libraries inside ``run`` so that ``damperlab --help``
is fast. Errors derived from :class:`engine.errors.DamperlabError` and errors of the
file system (``OSError``: read-only, full, an existing file where a folder belongs)
become one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from importlib import import_module

from engine.errors import DamperlabError

#: sub-command name -> module (in the order ``--help`` lists them): the explicit table of
#: every command; each module must exist
COMMANDS: dict[str, str] = {
    "run": "engine.cli.run",
    "simulate": "engine.cli.simulate",
    "characteristic": "engine.cli.characteristic",
    "modes": "engine.cli.modes",
    "design": "engine.cli.design",
    "fit": "engine.cli.fit",
    "report": "engine.cli.report",
    "optimize": "engine.cli.optimize",
    "morris": "engine.cli.morris",
    "follow-up": "engine.cli.follow_up",
    "path": "engine.cli.path",
    "calibrate": "engine.cli.calibrate",
    "compare": "engine.cli.compare",
    "check": "engine.cli.check",
    "app": "engine.cli.app",
}


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def command_modules() -> dict[str, object]:
    """Every sub-command's module, imported: a module missing from the package raises
    ``ModuleNotFoundError`` (a command is never dropped silently)."""
    return {name: import_module(path) for name, path in COMMANDS.items()}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full parser with every sub-command of :data:`COMMANDS`; with ``only`` (a
    command), that command's options alone and the others by name, their modules not
    imported (building every parser imported the study layer and pandas, 0.3-0.9 s)."""
    from engine import __version__

    parser = _Parser(prog="damperlab", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"damperlab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, path in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name)
            continue
        module = import_module(path)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``damperlab`` console script."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except DamperlabError as exc:
        print(f"damperlab {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system refused (read-only, full, not a folder, ...)
        where = getattr(args, "out", None) or getattr(args, "out_dir", None)
        print(f"damperlab {args.command}: error: {_os_error(exc, where)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"damperlab {args.command}: interrupted", file=sys.stderr)
        return 130


def _one_line(exc: BaseException) -> str:
    """The error's text on one line."""
    return " ".join(str(exc).split())


def _os_error(exc: OSError, where: str | None = None) -> str:
    """``FILE: reason`` of a file-system error (the file the OS named, else the command's
    output folder ``where``, and the reason)."""
    name = exc.filename if exc.filename is not None else (where or "")
    reason = exc.strerror or str(exc)
    return _one_line(f"{name}: {reason}" if name else reason)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
