"""Text → AST: the lark grammar in place.lark, every node keeping its source location."""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from itertools import pairwise
from pathlib import Path

import lark
from lark import Lark, Token, Tree

from .errors import MAX_DIAGNOSTICS, Diagnostic, Loc, SceneError, did_you_mean

MAX_INCLUDE_DEPTH = 16
MAX_NESTING = 32  # blocks inside blocks; the AST builder recurses once per level
_BOM = b"\xef\xbb\xbf"


@dataclass(frozen=True)
class Value:
    """One value after a key: a number, a vector `<a, b, ...>`, a "string" or a word."""

    kind: str  # "number" | "vector" | "string" | "word"
    value: float | tuple[float, ...] | str
    loc: Loc


@dataclass(frozen=True)
class Keyframe:
    """`VALUE* at FRAME` of a keyed item (scenec/animate/keys.py gives it meaning)."""

    values: tuple[Value, ...]
    frame: Value
    loc: Loc  # the `VALUE* at FRAME` text


@dataclass(frozen=True)
class Item:
    """`KEY VALUE*` or `KEY { ITEM* }` inside a block; a keyed item `KEY VALUE* at F, ...` has
    its keyframes in `keys` and the first keyframe's values in `values`."""

    key: str
    loc: Loc
    values: tuple[Value, ...] = ()
    block: tuple[Item, ...] | None = None
    keys: tuple[Keyframe, ...] = ()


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

    kind: str  # image camera light background solid model path place pov pov_include
    loc: Loc
    names: tuple[tuple[str, Loc], ...] = ()  # a named camera's NAME too
    shape: Shape | None = None
    items: tuple[Item, ...] = ()
    value: Value | None = None
    strings: tuple[Value, ...] = ()  # a `pov` statement's strings, one per line of SDL


@dataclass(frozen=True)
class SceneFile:
    """A parsed scene with its includes spliced in; `files` lists every file read."""

    path: Path
    statements: tuple[Statement, ...]
    files: tuple[Path, ...] = field(default=())
    errors: tuple[Diagnostic, ...] = ()  # syntax errors and unreadable includes, found while parsing
    broken: frozenset[str] = frozenset()  # names and statement kinds lost to a syntax error


@cache
def _parser() -> Lark:
    grammar = resources.files("scenec.lang").joinpath("place.lark").read_text()
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False,
                cache=_parser_cache(), cache_grammar=True)  # the grammar too: tests/fuzz reads it


def _parser_cache() -> str | bool:
    """Where lark keeps the analysed LALR tables (building them costs ~0.06 s a process, loading
    them ~6 ms): beside the grammar in __pycache__, as numba keeps its kernels, else in the
    user's cache folder, else nowhere. The file starts with a hash of the grammar, the options
    and lark's version; lark rebuilds (and rewrites) it when that does not match, and rebuilds
    when it cannot read it."""
    import os

    folders = [Path(__file__).with_name("__pycache__")]
    try:
        folders.append(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "scenec")
    except RuntimeError:  # no home folder
        pass
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(folder, os.W_OK):
            return str(folder / "place.lark.cache")
    return False


def grammar_text() -> str:
    return resources.files("scenec.lang").joinpath("place.lark").read_text()


class _Builder:
    """Walks lark's tree into the AST, making `Loc`s that carry their source line."""

    def __init__(self, file: str, lines: list[str], line0: int = 1, col0: int = 1):
        """`lines` are the whole file's; the text parsed starts at (line0, col0) of it."""
        self.file = file
        self.lines = lines
        self.line0, self.col0 = line0, col0
        self.errors: list[Diagnostic] = []

    def loc(self, line: int, col: int, length: int = 1) -> Loc:
        """A Loc from lark's (line, col) in the parsed text, in the file's coordinates."""
        if line == 1:
            col += self.col0 - 1
        line += self.line0 - 1
        text = self.lines[line - 1] if 0 < line <= len(self.lines) else ""
        return Loc(self.file, line, col, max(1, length), text)

    def number(self, tok: Token) -> float:
        x = float(tok)
        if not math.isfinite(x):
            self.errors.append(Diagnostic(self.tok_loc(tok), f"the number `{_short(str(tok))}` is too "
                                          "large", "numbers must be below 1e308 in size"))
            return 0.0
        return x

    def tok_loc(self, tok: Token) -> Loc:
        return self.loc(tok.line, tok.column, len(str(tok)))

    def tree_loc(self, tree: Tree) -> Loc:
        m = tree.meta
        length = m.end_column - m.column if m.end_line == m.line else 1
        return self.loc(m.line, m.column, length)

    def value(self, node: Tree) -> Value:
        loc = self.tree_loc(node)
        if node.data == "number":
            return Value("number", self.number(node.children[0]), loc)
        if node.data == "vector":
            return Value("vector", tuple(self.number(c) for c in node.children), loc)
        if node.data == "string":
            return Value("string", _unquote(str(node.children[0])), loc)
        return Value("word", str(node.children[0]), loc)

    def item(self, node: Tree) -> Item:
        key = node.children[0]
        if node.data == "block_item":
            return Item(str(key), self.tok_loc(key), block=tuple(self.items(node.children[1:])))
        rest = node.children[1:]
        if rest and isinstance(rest[-1], Tree) and rest[-1].data == "keys":
            return self.keyed_item(key, rest[:-1], rest[-1])
        return Item(str(key), self.tok_loc(key), values=tuple(self.value(c) for c in rest))

    def keyed_item(self, key: Token, first: list, keys: Tree) -> Item:
        """`KEY V* at F (, V* at F)*`: the first values come with the item; `keys` holds the
        first `frame`, then per further key its values and its `frame`."""
        frames: list[Keyframe] = []
        values = [self.value(c) for c in first]
        for child in keys.children:
            if child.data != "frame":
                values.append(self.value(child))
                continue
            frame = self.value(child.children[0])
            start = values[0].loc if values else frame.loc
            frames.append(Keyframe(tuple(values), frame, start))
            values = []
        return Item(str(key), self.tok_loc(key), values=frames[0].values, keys=tuple(frames))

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
        # the statement's word, in the file's coordinates (node.meta is in the parsed text's)
        loc = self.loc(node.meta.line, node.meta.column, len(kind) if kind != "block_stmt" else len(ch[0]))
        if kind == "block_stmt":
            return Statement(str(ch[0]), loc, items=tuple(self.items(ch[1:])))
        if kind == "camera":
            named = len(ch) > 1 and isinstance(ch[1], Token) and ch[1].type == "NAME"
            names = ((str(ch[1]), self.tok_loc(ch[1])),) if named else ()
            return Statement(kind, loc, names=names, items=tuple(self.items(ch[1 + named:])))
        if kind == "pov":
            return Statement(kind, loc, strings=tuple(
                Value("string", _unquote(str(t)), self.tok_loc(t)) for t in ch[1:]))
        if kind == "pov_include":
            return Statement(kind, loc, value=Value("string", _unquote(str(ch[1])), self.tok_loc(ch[1])))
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
    "BLOCK_KW": "`image`, `light` or `animate`", "CAMERA": "`camera`", "MESH": "`mesh`",
    "POV": "`pov`", "POV_INCLUDE": "`pov_include`", "_SOLID": "`solid`",
}
_STATEMENT_WORDS = ("image", "camera", "light", "animate", "background", "solid", "model", "path",
                    "place", "include", "pov", "pov_include")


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


_HIDDEN = re.compile(r'"([^"\\\n]|\\.)*"|//[^\n]*|/\*.*?\*/', re.S)


def _blank(text: str) -> str:
    """`text` with strings and comments replaced by spaces (newlines kept): positions stay."""
    return _HIDDEN.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)


def _line_col(text: str, i: int) -> tuple[int, int]:
    return text.count("\n", 0, i) + 1, i - (text.rfind("\n", 0, i) + 1) + 1


def _unclosed_brace(text: str) -> tuple[int, int] | None:
    """(line, col) of the first `{` never closed, ignoring strings and comments."""
    stripped = _blank(text)
    stack = []
    for m in re.finditer(r"[{}]", stripped):
        if m.group(0) == "{":
            stack.append(m.start())
        elif stack:
            stack.pop()
    return _line_col(stripped, stack[0]) if stack else None


_STATEMENT_START = re.compile(r"[{}]|(?<![A-Za-z0-9_])(?:image|camera|light|animate|background|solid|model"
                              r"|path|place|include|pov_include|pov)(?![A-Za-z0-9_])")


def statement_spans(text: str) -> list[tuple[int, int]]:
    """(start, end) offsets of the top-level statements, found without the grammar.

    A statement starts at a statement word outside every block and ends where the next one
    starts or where its block closes; the parser resynchronises at these after a syntax error.
    """
    stripped = _blank(text)
    cuts = {0, len(text)}
    depth = 0
    for m in _STATEMENT_START.finditer(stripped):
        tok = m.group(0)
        if tok == "{":
            depth += 1
        elif tok == "}":
            depth = max(0, depth - 1)
            if depth == 0:
                cuts.add(m.end())
        elif depth == 0:
            cuts.add(m.start())
    bounds = sorted(cuts)
    return [(a, b) for a, b in pairwise(bounds) if stripped[a:b].strip()]


def _too_deep(b: _Builder, text: str) -> Diagnostic | None:
    """An error at the first `{` nested deeper than MAX_NESTING, or None."""
    depth = 0
    for m in re.finditer(r"[{}]", _blank(text)):
        depth += 1 if m.group(0) == "{" else -1
        if depth > MAX_NESTING:
            return Diagnostic(b.loc(*_line_col(text, m.start())),
                              f"blocks nested more than {MAX_NESTING} deep", "close some blocks")
    return None


def _short(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[:n] + "..."


def _syntax_error(b: _Builder, text: str, exc: lark.exceptions.LarkError) -> SceneError:
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        hint = "strings use double quotes" if ch == "'" else ""
        shown = ch if ch.isprintable() else repr(ch)[1:-1]
        return SceneError.at(b.loc(exc.line, exc.column), f"unexpected character `{shown}`", hint)
    if isinstance(exc, lark.exceptions.UnexpectedToken | lark.exceptions.UnexpectedEOF):
        tok = getattr(exc, "token", None)
        expected = set(getattr(exc, "expected", ()) or ())
        if tok is None or tok.type == "$END":
            where = _unclosed_brace(text)
            if where:
                return SceneError.at(b.loc(*where), "this `{` is never closed",
                                     "add the missing `}` at the end of the block")
            return SceneError.at(b.loc(*_line_col(text, len(text))),
                                 "unexpected end of file",
                                 "expected " + ", ".join(_describe(expected)))
        loc = b.tok_loc(tok)
        got = f"`{_short(str(tok))}`" if tok.type != "$END" else "end of file"
        where = _unclosed_brace(text)
        opened = b.loc(*where) if where else None
        if opened and (opened.line, opened.col) < (loc.line, loc.col) and tok.type != "RBRACE":
            where = (opened.line, opened.col)
            return SceneError([
                Diagnostic(opened, "this `{` is never closed",
                           f"add the missing `}}` before line {loc.line}"),
                Diagnostic(loc, f"unexpected {got}: this is still inside the block opened at "
                           f"line {where[0]}")])
        hint = ""
        if tok.type == "NAME" and {"BLOCK_KW", "_SOLID"} & expected:
            hint = did_you_mean(str(tok), _STATEMENT_WORDS)
            return SceneError.at(loc, f"unknown statement {got}", hint)
        if tok.type == "WORD" and "NAME" in expected:
            return SceneError.at(loc, f"{got} is a reserved word and cannot be a key or a name",
                                 "pick another name")
        if tok.type == "RBRACE" and "_SOLID" in expected:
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
    """Parse one file's text (includes are not followed here); raises every syntax error."""
    statements, errors, _ = parse_recovering(text, file)
    if errors:
        raise SceneError(errors)
    return statements


def parse_recovering(text: str, file: str = "<string>"
                     ) -> tuple[tuple[Statement, ...], list[Diagnostic], frozenset[str]]:
    """(statements, errors, broken): after a syntax error, parsing resumes at the next
    statement (`statement_spans`), so one file reports up to MAX_DIAGNOSTICS of them.

    `broken` holds the names and statement kinds of the statements lost to errors, so that
    the resolver does not report them missing too.
    """
    lines = text.splitlines()
    b = _Builder(file, lines)
    deep = _too_deep(b, text)
    if deep is not None:
        return (), [deep], frozenset({"*"})
    try:
        tree = _parser().parse(text)
        statements = tuple(_flatten(b, tree))
        return statements, b.errors, frozenset()
    except lark.exceptions.LarkError:
        pass
    statements: list[Statement] = []
    errors: list[Diagnostic] = []
    broken: set[str] = set()

    def piece(a: int, b: int, alone: bool) -> bool:
        """Parse text[a:b]; on an error, report it (when `alone`) and return False."""
        cb = _Builder(file, lines, *_line_col(text, a))
        try:
            statements.extend(_flatten(cb, _parser().parse(text[a:b])))
        except lark.exceptions.LarkError as exc:
            if alone:
                errors.extend(_syntax_error(cb, text[a:b], exc).diagnostics)
                head = re.match(r"\s*([A-Za-z_]\w*)(?:\s+([A-Za-z_]\w*))?", text[a:b])
                broken.update(g for g in (head.groups() if head else ()) if g)
            return False
        errors.extend(cb.errors)
        return True

    spans = statement_spans(text)
    starts = [a for a, _ in spans]
    i = 0
    # Parse the rest of the file in one go; at an error, the statements before the failing one
    # are parsed together and the failing one alone, so a file costs O(errors) parses.
    while i < len(spans) and len(errors) < MAX_DIAGNOSTICS:
        try:
            _parser().parse(text[starts[i]:])
            piece(starts[i], len(text), True)
            break
        except lark.exceptions.LarkError as exc:
            at = starts[i] + _error_offset(exc, len(text) - starts[i])
        j = max(i, bisect.bisect_right(starts, at) - 1)
        if j > i and not piece(starts[i], starts[j], False):
            for k in range(i, j):
                piece(*spans[k], True)
        piece(*spans[j], True)
        i = j + 1
    return tuple(statements), errors, frozenset(broken)


def _flatten(b: _Builder, tree: Tree):
    for node in tree.children:
        if node.data == "include":
            tok = node.children[0]
            yield Statement("include", b.tok_loc(tok), value=Value("string", _unquote(str(tok)),
                                                                    b.tok_loc(tok)))
        else:
            yield b.statement(node)


def _error_offset(exc: lark.exceptions.LarkError, end: int) -> int:
    """Where in the parsed text lark stopped (its end for an unexpected end of file)."""
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        return exc.pos_in_stream
    tok = getattr(exc, "token", None)
    start = getattr(tok, "start_pos", None)
    return start if isinstance(start, int) else end


def decode(data: bytes, file: str) -> str:
    """A scene file's bytes as text: UTF-8, a leading byte-order mark dropped; anything else
    is an error at the first byte that is not UTF-8."""
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise SceneError.at(Loc(file, 1, 1), "the file is UTF-16 text", "save it as UTF-8")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        good = data[:exc.start].decode("utf-8")
        line, col = _line_col(good, len(good))
        rest = data[exc.start:].split(b"\n", 1)[0].decode("utf-8", "replace")
        raise SceneError.at(Loc(file, line, col, 1, good[good.rfind("\n") + 1:] + rest),
                            f"byte 0x{data[exc.start]:02X} is not UTF-8 text",
                            "save the file as UTF-8") from None


@dataclass
class _Reading:
    """What parsing a scene and its includes collects besides the statements."""

    files: list[Path] = field(default_factory=list)
    errors: list[Diagnostic] = field(default_factory=list)
    broken: set[str] = field(default_factory=set)


def parse_file(path: str | Path, display: str | None = None) -> SceneFile:
    """Parse a scene file and splice in its `include`s (relative to the including file).

    The scene file itself must be readable (else SceneError); syntax errors and unreadable
    includes are collected in `SceneFile.errors`, and parsing goes on past them.
    """
    path = Path(path)
    reading = _Reading()
    display = display or str(path)
    statements = list(_parse_recursive(path, display, None, (), reading))
    if not statements and not reading.errors:
        first = _read(path, display, None).split("\n", 1)[0]
        reading.errors.append(Diagnostic(Loc(display, 1, 1, 1, first), "the file has no statements",
                                         "a scene needs at least `camera { location <0, 2, -5> }`"))
        reading.broken.add("camera")
    return SceneFile(path, tuple(statements), tuple(reading.files),
                     tuple(reading.errors[:MAX_DIAGNOSTICS]), frozenset(reading.broken))


def _read(path: Path, display: str, at: Loc | None) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        hint = "paths are relative to the file that includes them" if at else "check the path"
        raise SceneError.at(at, f"no such file: `{display}`", hint) from None
    except IsADirectoryError:
        raise SceneError.at(at, f"`{display}` is a folder, not a scene file") from None
    except OSError as exc:
        raise SceneError.at(at, f"cannot read `{display}`: {exc.strerror or exc}") from None
    except ValueError:  # a NUL character in the name
        raise SceneError.at(at, "the file name contains a NUL character") from None
    return decode(data, display)


def _parse_recursive(path: Path, display: str, at: Loc | None, stack: tuple[Path, ...],
                     reading: _Reading):
    if "\0" in str(path):
        raise SceneError.at(at, "the file name contains a NUL character")
    real = path.resolve()
    if real in stack:
        raise SceneError.at(at, f"`{display}` includes itself", "remove the include cycle")
    if len(stack) >= MAX_INCLUDE_DEPTH:
        raise SceneError.at(at, f"includes nested more than {MAX_INCLUDE_DEPTH} deep")
    text = _read(path, display, at)
    reading.files.append(real)
    statements, errors, broken = parse_recovering(text, display)
    reading.errors.extend(errors)
    reading.broken |= broken
    for st in statements:
        if st.kind != "include":
            yield st
            continue
        rel = st.value.value
        child = path.parent / rel
        child_display = str(Path(display).parent / rel)
        try:
            yield from _parse_recursive(child, child_display, st.loc, stack + (real,), reading)
        except SceneError as exc:  # an unreadable include: report it and go on with the rest
            reading.errors.extend(exc.diagnostics)
            reading.broken.add("*")
