"""Source locations and the errors a user can cause, printed `file:line:col` with a caret."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass, field

MAX_DIAGNOSTICS = 20


@dataclass(frozen=True)
class Loc:
    """A span in a scene file: 1-based line and column, `length` characters wide."""

    file: str
    line: int
    col: int
    length: int = 1
    line_text: str = field(default="", compare=False, repr=False)

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Diagnostic:
    """One message about one place; `severity` is "error" or "warning"; `note` says more
    (e.g. the generated file and line behind a POV-Ray error)."""

    loc: Loc | None
    message: str
    hint: str = ""
    severity: str = "error"
    note: str = ""

    def format(self) -> str:
        """The compiler-style text: location, message, the source line, a caret, the hint."""
        head = f"{self.loc}: {self.severity}: {self.message}" if self.loc else (
            f"scenec: {self.severity}: {self.message}")
        lines = [head]
        if self.loc and self.loc.line_text:
            text = self.loc.line_text.expandtabs(1).rstrip("\n")
            lines.append(f"    {text}")
            width = max(1, min(self.loc.length, len(text) - self.loc.col + 1))
            lines.append("    " + " " * (self.loc.col - 1) + "^" + "~" * (width - 1))
        if self.hint:
            lines.append(f"  hint: {self.hint}")
        if self.note:
            lines.append(f"  note: {self.note}")
        return "\n".join(lines)


class SceneError(Exception):
    """Errors in a scene the user wrote; carries every diagnostic collected (at most 20)."""

    def __init__(self, diagnostics: Iterable[Diagnostic]):
        self.diagnostics = list(diagnostics)[:MAX_DIAGNOSTICS]
        super().__init__(self.format())

    @classmethod
    def at(cls, loc: Loc | None, message: str, hint: str = "") -> SceneError:
        return cls([Diagnostic(loc, message, hint)])

    def format(self) -> str:
        text = "\n".join(d.format() for d in self.diagnostics)
        n = len(self.diagnostics)
        if n >= MAX_DIAGNOSTICS:
            text += f"\nscenec: stopped after {MAX_DIAGNOSTICS} errors"
        return text


class Collector:
    """Gathers diagnostics while a stage keeps going, then raises them together."""

    def __init__(self) -> None:
        self.errors: list[Diagnostic] = []
        self.warnings: list[Diagnostic] = []

    def error(self, loc: Loc | None, message: str, hint: str = "") -> None:
        self.errors.append(Diagnostic(loc, message, hint))

    def warn(self, loc: Loc | None, message: str, hint: str = "") -> None:
        self.warnings.append(Diagnostic(loc, message, hint, severity="warning"))

    def extend(self, error: SceneError) -> None:
        self.errors.extend(error.diagnostics)

    def raise_if_any(self) -> None:
        """Raise every error collected, in the order of the files' lines."""
        if self.errors:
            raise SceneError(sorted(self.errors, key=_order))


def _order(d: Diagnostic) -> tuple:
    return (d.loc is not None, d.loc.file if d.loc else "", d.loc.line if d.loc else 0,
            d.loc.col if d.loc else 0)


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """A hint naming the closest choice, or listing the choices when none is close."""
    choices = sorted(set(choices))
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    if close:
        return f"did you mean `{close[0]}`?"
    if len(choices) <= 12:
        return "expected one of: " + ", ".join(f"`{c}`" for c in choices)
    return ""
