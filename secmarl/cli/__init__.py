"""The ``secmarl`` command line: one entry point, one module per sub-command.

Each sub-command module in :data:`SUBCOMMANDS` exposes ``register(subparsers)``, which adds its
parser and sets ``func`` to a handler ``(args) -> int``.  Exit codes: 0 ok, 1 a property is
violated (LTL or security), 2 bad input (any :class:`secmarl.errors.InputError`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from secmarl.errors import BackendUnavailableError, InputError, NoPlanError, SecmarlError

__all__ = ["main", "build_parser"]

#: The sub-commands, in the order ``secmarl --help`` lists them, with their one-line help.  Only
#: the sub-command that runs is imported (``secmarl --version`` and ``--help`` import none);
#: ``tests/test_cli_startup.py`` checks that these lines equal each module's own ``help=``.
SUMMARIES = {
    "scenario": "check or show a scenario file",
    "ltl": "translate LTL to Büchi automata, check lasso words",
    "plan": "optimal secure plan of a scenario (Algorithm 1)",
    "verify": "verify logged rollouts (LTL task, Type-A/B security)",
    "demo": "plan the case study, fly it in the environment, verify it, draw it",
    "rl": "train / evaluate / compare RL policies (extra `rl`)",
}
SUBCOMMANDS = tuple(SUMMARIES)


def build_parser(command: str | None = None, *, stubs: bool = False) -> argparse.ArgumentParser:
    """The top-level parser.

    Parameters
    ----------
    command
        With ``stubs=True``: the one sub-command to register in full (its module is imported);
        the others get a stub that only shows their help line.  ``None``: every sub-command in
        full (or, with ``stubs=True``, none).
    stubs
        Register the sub-commands other than ``command`` as stubs (what :func:`main` does).
    """
    from secmarl import __version__

    parser = argparse.ArgumentParser(
        prog="secmarl",
        description="Security-aware multi-agent LTL planning, environment and verifier.",
    )
    parser.add_argument("--version", action="version", version=f"secmarl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in SUBCOMMANDS:
        if stubs and name != command:
            sub.add_parser(name, help=SUMMARIES[name], add_help=False)
            continue
        module_name = f"secmarl.cli.{name}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:  # a sub-command not built yet
            if err.name == module_name:
                continue
            raise
        module.register(sub)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The sub-command named in ``argv`` (its first word that is not an option), if any."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in SUMMARIES else None
    return None


class Terminated(SystemExit):
    """Raised in the main thread on SIGTERM / SIGHUP, so that every ``finally`` and every
    temporary-file cleanup runs (``atomic_path``, the demo's staging folder); exit ``128 + N``."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated(128 + signum)


@contextlib.contextmanager
def _cleanup_on_signals() -> Iterator[None]:
    """Turn SIGTERM and SIGHUP into :class:`Terminated` while a command runs (main thread only;
    the previous handlers are restored afterwards, so in-process callers keep theirs)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    kinds = [getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)]
    previous = {k: signal.getsignal(k) for k in kinds}
    for k in kinds:
        if previous[k] in (signal.SIG_DFL, None):  # a handler someone installed is kept
            signal.signal(k, _terminate)
    try:
        yield
    finally:
        for k, handler in previous.items():
            if handler is not None:
                signal.signal(k, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code instead of exiting."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_in(argv), stubs=True)
    args = parser.parse_args(argv)
    with _cleanup_on_signals():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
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
