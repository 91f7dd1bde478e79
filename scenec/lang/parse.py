"""Text → AST: the lark grammar in place.lark, every node keeping its source location."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import lark
from lark import Lark, Token, Tree

from .errors import Diagnostic, Loc, SceneError, did_you_mean

MAX_INCLUDE_DEPTH = 16


@dataclass(frozen=True)
class Value:
    """One value after a key: a number, a vector `<a, b, ...>`, a "string" or a word."""

    kind: str  # "number" | "vector" | "string" | "word"
    value: float | tuple[float, ...] | str
    loc: Loc


@dataclass(frozen=True)
class Item:
    """`KEY VALUE*` or `KEY { ITEM* }` inside a block."""

    key: str
    loc: Loc
    values: tuple[Value, ...] = ()
    block: tuple[Item, ...] | None = None


@dataclass(frozen=True)
class Shape:
    """`mesh "file"` (kind "mesh", `path` set) or `NAME { ITEM* }` (a procedural shape)."""

    kind: str
    loc: Loc
    path: str = ""
    items: tuple[Item, ...] = ()


@dataclass(frozen=True)
class Statement:
    """A top-level statement. `names` holds NAME, or MODEL and PATH for `place`."""

    kind: str  # image camera light background solid model path place
    loc: Loc
    names: tuple[tuple[str, Loc], ...] = ()
    shape: Shape | None = None
    items: tuple[Item, ...] = ()
    value: Value | None = None


@dataclass(frozen=True)
class SceneFile:
    """A parsed scene with its includes spliced in; `files` lists every file read."""

    path: Path
    statements: tuple[Statement, ...]
    files: tuple[Path, ...] = field(default=())


@cache
def _parser() -> Lark:
    grammar = resources.files("scenec.lang").joinpath("place.lark").read_text()
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False)


def grammar_text() -> str:
    return resources.files("scenec.lang").joinpath("place.lark").read_text()


class _Builder:
    """Walks lark's tree into the AST, making `Loc`s that carry their source line."""

    def __init__(self, file: str, text: str):
        self.file = file
        self.lines = text.splitlines()

    def loc(self, line: int, col: int, length: int = 1) -> Loc:
        text = self.lines[line - 1] if 0 < line <= len(self.lines) else ""
        return Loc(self.file, line, col, max(1, length), text)

    def tok_loc(self, tok: Token) -> Loc:
        return self.loc(tok.line, tok.column, len(str(tok)))

    def tree_loc(self, tree: Tree) -> Loc:
        m = tree.meta
        length = m.end_column - m.column if m.end_line == m.line else 1
        return self.loc(m.line, m.column, length)

    def value(self, node: Tree) -> Value:
        loc = self.tree_loc(node)
        if node.data == "number":
            return Value("number", float(node.children[0]), loc)
        if node.data == "vector":
            return Value("vector", tuple(float(c) for c in node.children), loc)
        if node.data == "string":
            return Value("string", _unquote(str(node.children[0])), loc)
        return Value("word", str(node.children[0]), loc)

    def item(self, node: Tree) -> Item:
        key = node.children[0]
        if node.data == "block_item":
            return Item(str(key), self.tok_loc(key), block=tuple(self.items(node.children[1:])))
        return Item(str(key), self.tok_loc(key), values=tuple(self.value(c) for c in node.children[1:]))

    def items(self, nodes) -> list[Item]:
        return [self.item(n) for n in nodes if isinstance(n, Tree)]

    def shape(self, node: Tree) -> Shape:
        head = node.children[0]
        if node.data == "mesh_shape":
            return Shape("mesh", self.tok_loc(node.children[1]), path=_unquote(str(node.children[1])))
        return Shape(str(head), self.tok_loc(head), items=tuple(self.items(node.children[1:])))

    def statement(self, node: Tree) -> Statement:
        kind = node.data
        ch = node.children
        loc = self.tree_loc(node)
        loc = self.loc(loc.line, loc.col, len(kind) if kind != "block_stmt" else len(ch[0]))
        if kind == "block_stmt":
            return Statement(str(ch[0]), loc, items=tuple(self.items(ch[1:])))
        if kind == "background":
            return Statement(kind, loc, value=self.value(ch[0]))
        if kind in ("solid", "model"):
            return Statement(kind, loc, names=((str(ch[0]), self.tok_loc(ch[0])),),
                             shape=self.shape(ch[1]), items=tuple(self.items(ch[2:])))
        if kind == "path":
            return Statement(kind, loc, names=((str(ch[0]), self.tok_loc(ch[0])),),
                             items=tuple(self.items(ch[1:])))
        if kind == "place":
            names = ((str(ch[0]), self.tok_loc(ch[0])), (str(ch[1]), self.tok_loc(ch[1])))
            return Statement(kind, loc, names=names, items=tuple(self.items(ch[2:])))
        raise AssertionError(kind)


def _unquote(s: str) -> str:
    return re.sub(r"\\(.)", r"\1", s[1:-1])


_TOKEN_NAMES = {
    "NAME": "a name", "SIGNED_NUMBER": "a number", "STRING": "a \"string\"",
    "WORD": "a word value", "LBRACE": "`{`", "RBRACE": "`}`", "LESSTHAN": "`<`",
    "MORETHAN": "`>`", "COMMA": "`,`", "$END": "end of file",
    "BLOCK_KW": "`image`, `camera` or `light`", "MESH": "`mesh`",
}
_STATEMENT_WORDS = ("image", "camera", "light", "background", "solid", "model", "path",
                    "place", "include")


def _describe(expected: set[str]) -> list[str]:
    parser = _parser()
    out = []
    for name in sorted(expected):
        if name in _TOKEN_NAMES:
            out.append(_TOKEN_NAMES[name])
            continue
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            pattern = None
        out.append(f"`{pattern.value}`" if isinstance(pattern, lark.lexer.PatternStr) else name)
    return sorted(set(out))


def _unclosed_brace(text: str) -> tuple[int, int] | None:
    """(line, col) of the first `{` never closed, ignoring strings and comments."""
    stripped = re.sub(r'"([^"\\\n]|\\.)*"|//[^\n]*|/\*(.|\n)*?\*/',
                      lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
    stack = []
    for i, ch in enumerate(stripped):
        if ch == "{":
            stack.append(i)
        elif ch == "}" and stack:
            stack.pop()
    if not stack:
        return None
    i = stack[0]
    line = stripped.count("\n", 0, i) + 1
    return line, i - (stripped.rfind("\n", 0, i) + 1) + 1


def _syntax_error(b: _Builder, text: str, exc: lark.exceptions.LarkError) -> SceneError:
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        hint = "strings use double quotes" if ch == "'" else ""
        return SceneError.at(b.loc(exc.line, exc.column), f"unexpected character `{ch}`", hint)
    if isinstance(exc, lark.exceptions.UnexpectedToken | lark.exceptions.UnexpectedEOF):
        tok = getattr(exc, "token", None)
        expected = set(getattr(exc, "expected", ()) or ())
        if tok is None or tok.type == "$END":
            where = _unclosed_brace(text)
            if where:
                return SceneError.at(b.loc(*where), "this `{` is never closed",
                                     "add the missing `}` at the end of the block")
            n = len(b.lines)
            return SceneError.at(b.loc(n, len(b.lines[-1]) + 1 if b.lines else 1),
                                 "unexpected end of file",
                                 "expected " + ", ".join(_describe(expected)))
        loc = b.tok_loc(tok)
        got = f"`{tok}`" if tok.type != "$END" else "end of file"
        where = _unclosed_brace(text)
        if where and where < (loc.line, loc.col) and tok.type != "RBRACE":
            return SceneError([
                Diagnostic(b.loc(*where), "this `{` is never closed",
                           f"add the missing `}}` before line {loc.line}"),
                Diagnostic(loc, f"unexpected {got}: this is still inside the block opened at "
                           f"line {where[0]}")])
        hint = ""
        if tok.type == "NAME" and {"BLOCK_KW", "SOLID"} & expected:
            hint = did_you_mean(str(tok), _STATEMENT_WORDS)
            return SceneError.at(loc, f"unknown statement {got}", hint)
        if tok.type == "WORD" and "NAME" in expected:
            return SceneError.at(loc, f"{got} is a reserved word and cannot be a key or a name",
                                 "pick another name")
        if tok.type == "RBRACE" and "SOLID" in expected:
            return SceneError.at(loc, "unmatched `}`", "remove it, or open a block before it")
        description = _describe(expected)
        if expected and expected <= {"NAME", "MESH"}:
            return SceneError.at(loc, f"expected a shape, got {got}",
                                 "a solid or model starts with its shape: `box { ... }`, "
                                 "`mesh \"file.obj\"` ...")
        if len(description) > 6:
            description = description[:6] + ["..."]
        return SceneError.at(loc, f"unexpected {got}", "expected " + ", ".join(description))
    return SceneError.at(None, str(exc))


def parse_text(text: str, file: str = "<string>") -> tuple[Statement, ...]:
    """Parse one file's text (includes are not followed here)."""
    b = _Builder(file, text)
    try:
        tree = _parser().parse(text)
    except lark.exceptions.LarkError as exc:
        raise _syntax_error(b, text, exc) from None
    return tuple(_flatten(b, tree))


def _flatten(b: _Builder, tree: Tree):
    for node in tree.children:
        if node.data == "include":
            tok = node.children[0]
            yield Statement("include", b.tok_loc(tok), value=Value("string", _unquote(str(tok)),
                                                                    b.tok_loc(tok)))
        else:
            yield b.statement(node)


def parse_file(path: str | Path, display: str | None = None) -> SceneFile:
    """Parse a scene file and splice in its `include`s (relative to the including file)."""
    path = Path(path)
    files: list[Path] = []
    statements = list(_parse_recursive(path, display or str(path), None, (), files))
    return SceneFile(path, tuple(statements), tuple(files))


def _parse_recursive(path: Path, display: str, at: Loc | None, stack: tuple[Path, ...],
                     files: list[Path]):
    real = path.resolve()
    if real in stack:
        raise SceneError.at(at, f"`{display}` includes itself", "remove the include cycle")
    if len(stack) >= MAX_INCLUDE_DEPTH:
        raise SceneError.at(at, "includes nested too deeply")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError.at(at, f"no such file: `{display}`",
                            "paths are relative to the file that includes them") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError.at(at, f"cannot read `{display}`: {exc}") from None
    files.append(real)
    for st in parse_text(text, display):
        if st.kind != "include":
            yield st
            continue
        rel = st.value.value
        child = path.parent / rel
        child_display = str(Path(display).parent / rel)
        yield from _parse_recursive(child, child_display, st.loc, stack + (real,), files)
