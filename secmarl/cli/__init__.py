"""The ``secmarl`` command line: one entry point, one module per sub-command.

Each sub-command module in :data:`SUBCOMMANDS` exposes ``register(subparsers)``, which adds its
parser and sets ``func`` to a handler ``(args) -> int``.  Exit codes: 0 ok, 1 a property is
violated (LTL or security), 2 bad input (any :class:`secmarl.errors.InputError`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from secmarl.errors import BackendUnavailableError, InputError, NoPlanError, SecmarlError

__all__ = ["main", "build_parser"]

SUBCOMMANDS = ("scenario", "ltl", "plan", "verify", "demo", "rl")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available sub-command registered."""
    from secmarl import __version__

    parser = argparse.ArgumentParser(
        prog="secmarl",
        description="Security-aware multi-agent LTL planning, environment and verifier.",
    )
    parser.add_argument("--version", action="version", version=f"secmarl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in SUBCOMMANDS:
        module_name = f"secmarl.cli.{name}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:  # a sub-command not built yet
            if err.name == module_name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code instead of exiting."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as err:
        print(f"secmarl {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BackendUnavailableError as err:
        print(f"secmarl {args.command}: error: {err}", file=sys.stderr)
        return 2
    except NoPlanError as err:
        print(f"secmarl {args.command}: no plan: {err} (stage: {err.stage})", file=sys.stderr)
        return 1
    except SecmarlError as err:
        print(f"secmarl {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except MemoryError:  # the work outgrew the machine (e.g. a search past its budget's reach)
        print(
            f"secmarl {args.command}: error: out of memory; bound the work (for plan:"
            " --max-states, --timeout) or simplify the input",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:  # output piped into `head` and closed early
        _silence_stdout()
        return 0


def _silence_stdout() -> None:
    """After a broken pipe, point stdout at devnull so interpreter shutdown does not raise."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
