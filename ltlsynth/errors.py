"""The one exception hierarchy of ltlsynth.

Every bad input ends in a subclass of :class:`LtlsynthError`; the CLI prints its message on
one line and exits with code 2.  Errors that point into a text carry ``source`` (a file name
or ``"<formula>"``), ``line`` and ``column`` (both 1-based).
"""

from __future__ import annotations


class LtlsynthError(Exception):
    """Base class of every error ltlsynth raises on purpose."""

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.source = source
        self.line = line
        self.column = column

    def location(self) -> str:
        """Return ``source:line:column`` (the parts that are known), or an empty string."""
        parts = [p for p in (self.source, self.line, self.column) if p is not None]
        return ":".join(str(p) for p in parts)

    def one_line(self) -> str:
        """Return the message prefixed by its location, on a single line."""
        return " ".join(str(self).split())

    def __str__(self) -> str:
        loc = self.location()
        return f"{loc}: {self.message}" if loc else self.message


class ParseError(LtlsynthError):
    """A text (formula, HOA, never claim, spec) could not be parsed.

    ``text`` is the offending line, so :meth:`caret` can point at the column.
    """

    def __init__(
        self,
        message: str,
        *,
        text: str = "",
        source: str | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        super().__init__(message, source=source, line=line, column=column)
        self.text = text

    def caret(self) -> str:
        """Return the offending line and a caret under the column (two lines)."""
        if not self.text or self.column is None:
            return ""
        line_text = self.text.splitlines()[0] if self.text.splitlines() else ""
        return f"{line_text}\n{' ' * (self.column - 1)}^"


class FormulaError(LtlsynthError):
    """A formula is well formed but unusable here (e.g. too many atomic propositions)."""


class AutomatonError(LtlsynthError):
    """An automaton is malformed, too large, or of the wrong kind for an operation."""


class SpecError(LtlsynthError):
    """A spec file is invalid: unknown environment, unbound AP, bad option."""


class MapError(LtlsynthError):
    """An environment map (TOML) is invalid; the message names the file and the key."""


class EnvError(LtlsynthError):
    """An environment cannot be loaded or was used wrongly."""


class PolicyError(LtlsynthError):
    """A policy file is missing, truncated, of another format, or unsafe to load."""


class CheckError(LtlsynthError):
    """A check or certificate cannot be computed with the given options."""


class ToolError(LtlsynthError):
    """An external tool (crosscheck) failed, timed out, or printed something unreadable."""


class ResourceLimitError(LtlsynthError):
    """A construction exceeded a configured budget (states, time)."""
