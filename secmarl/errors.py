"""The exception tree of secmarl.

Every error a user can cause derives from :class:`SecmarlError` and from the builtin that fits
it (``ValueError`` for bad input, ``ImportError`` for a missing optional backend, ...), so
callers can catch either.  Errors caused by bad input (:class:`InputError` and its children) carry
the file, line and field they concern; the CLI prints them as ``file:line: field: message`` and
exits with code 2.

Examples
--------
>>> from secmarl.errors import ScenarioError
>>> str(ScenarioError("must be > 0", file="s.toml", line=3, field="control.horizon"))
's.toml:3: control.horizon: must be > 0'
"""

from __future__ import annotations

__all__ = [
    "SecmarlError",
    "InputError",
    "ScenarioError",
    "ArgumentTypeError",
    "ScenarioTypeError",
    "LTLSyntaxError",
    "RolloutError",
    "PlanFormatError",
    "BackendUnavailableError",
    "NoPlanError",
    "SolverError",
    "OutputError",
    "BudgetExceededError",
    "TranslationBudgetError",
]


class SecmarlError(Exception):
    """Base class of every error raised by secmarl."""


class InputError(SecmarlError, ValueError):
    """Bad user input: a file, a formula, a flag.  The CLI exits with code 2.

    Parameters
    ----------
    message
        What is wrong, in words the user can act on.
    file, line, field
        Where: the file (path as given), the 1-based line, and the dotted field name
        (``regions[2].vertices``); each optional.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        self.field = field
        super().__init__(self._render())

    def _render(self) -> str:
        where = ""
        if self.file is not None:
            where = self.file + (f":{self.line}" if self.line is not None else "") + ": "
        elif self.line is not None:
            where = f"line {self.line}: "
        field = f"{self.field}: " if self.field else ""
        return f"{where}{field}{self.message}"

    def __reduce__(self):  # keep keyword arguments through pickling (multiprocessing)
        return (_rebuild, (type(self), self.message, self.file, self.line, self.field))


def _rebuild(cls, message, file, line, field):
    return cls(message, file=file, line=line, field=field)


class ScenarioError(InputError):
    """A scenario file is malformed or inconsistent."""


class ArgumentTypeError(InputError, TypeError):
    """An argument of a public function has the wrong type; also a ``TypeError``.

    ``field`` names the argument (``automaton``, ``wts``, ``beta``, ...).
    """


class ScenarioTypeError(ScenarioError, ArgumentTypeError):
    """A scenario argument has the wrong type (neither a Scenario, a path nor a name)."""


class RolloutError(InputError):
    """A rollout log is malformed or is not a run of the scenario's abstraction."""


class PlanFormatError(InputError):
    """A plan / lasso document given to ``secmarl plan --evaluate`` is malformed."""


class LTLSyntaxError(InputError):
    """An LTL formula does not parse.

    Parameters
    ----------
    message
        What the parser expected.
    formula
        The whole formula text.
    position
        0-based character offset of the offending character.
    """

    def __init__(self, message: str, formula: str, position: int, **where) -> None:
        self.formula = formula
        self.position = position
        super().__init__(message, **where)

    def _render(self) -> str:
        base = super()._render()
        caret = " " * self.position + "^"
        return f"{base} at position {self.position}\n  {self.formula}\n  {caret}"

    def __reduce__(self):
        return (
            _rebuild_ltl,
            (self.message, self.formula, self.position, self.file, self.line, self.field),
        )


def _rebuild_ltl(message, formula, position, file, line, field):
    return LTLSyntaxError(message, formula, position, file=file, line=line, field=field)


class BackendUnavailableError(SecmarlError, ImportError):
    """An optional backend (e.g. Spot) was requested but cannot be imported."""


class NoPlanError(SecmarlError, RuntimeError):
    """No secure satisfying plan exists.

    Parameters
    ----------
    message
        Human readable reason.
    stage
        Which stage emptied the search, e.g. ``"type_b"``, ``"twin"``, ``"prefix"``, ``"suffix"``.
    diagnosis
        A :class:`secmarl.plan.diagnosis.Diagnosis` (which requirement fails and why), if computed.
    """

    def __init__(self, message: str, *, stage: str, diagnosis=None) -> None:
        self.stage = stage
        self.diagnosis = diagnosis
        super().__init__(message)

    def __reduce__(self):
        return (_rebuild_noplan, (str(self), self.stage, self.diagnosis))


def _rebuild_noplan(message, stage, diagnosis=None):
    return NoPlanError(message, stage=stage, diagnosis=diagnosis)


class SolverError(SecmarlError, RuntimeError):
    """A numerical solver failed in a way that is not an infeasibility verdict."""


class OutputError(InputError):
    """An output path cannot be used: a folder, a non-regular file, one of the command's inputs,
    a folder that is missing or not writable.  Checked before the work starts (exit code 2)."""


class BudgetExceededError(InputError):
    """A stage ran past its budget (``--max-states``, ``--timeout``): exit code 2.

    Parameters
    ----------
    message
        What was exceeded, with the size reached.
    stage
        The stage that stopped, e.g. ``"product"``, ``"search"``, ``"translation"``.
    """

    def __init__(self, message: str, *, stage: str, **where) -> None:
        self.stage = stage
        super().__init__(message, **where)

    def __reduce__(self):
        return (_rebuild_budget, (self.message, self.stage, self.file, self.line, self.field))


def _rebuild_budget(message, stage, file, line, field):
    return BudgetExceededError(message, stage=stage, file=file, line=line, field=field)


class TranslationBudgetError(BudgetExceededError):
    """LTL -> Büchi translation stopped at its state budget (the CLI exits with code 2).

    Parameters
    ----------
    message
        What was exceeded, naming the stage and the size reached.
    stage
        The stage that hit the budget (``"degeneralize"``, ``"gba products"``, ...).
    size, limit
        The size reached and the budget.
    """

    def __init__(self, message: str, *, stage: str, size: int, limit: int, **where) -> None:
        self.size = size
        self.limit = limit
        super().__init__(message, stage=stage, **where)

    def __reduce__(self):
        return (
            _rebuild_translation_budget,
            (self.message, self.stage, self.size, self.limit, self.file, self.line, self.field),
        )


def _rebuild_translation_budget(message, stage, size, limit, file, line, field):
    return TranslationBudgetError(
        message, stage=stage, size=size, limit=limit, file=file, line=line, field=field
    )
