"""Tokenizer for ``.scd`` scene files (docs/contract.md section 1).

A scene file is a stream of five kinds of token: ``(``, ``)``, words (names and
numbers), ``"strings"`` (file names) and ``{expressions}``. ``#`` starts a comment
that runs to the end of the line, everywhere except inside a string. Every token
carries the :class:`~raytracer.core.errors.Location` of its first character: 1-based
line and column, columns counting characters, with CRLF, LF and a lone CR each
ending a line.

A scene file is untrusted input, so anything the format has no use for is an
error at its position: a stray ``}``, a control character (tab is whitespace),
and bytes that are not UTF-8 (:func:`decode` keeps them as lone surrogates, which
the tokenizer then reports as the bytes they were).

Examples
--------
>>> [(tok.kind.name, tok.text, tok.where.col) for tok in tokenize("(ma .5)")]
[('LPAREN', '(', 1), ('WORD', 'ma', 2), ('WORD', '.5', 5), ('RPAREN', ')', 7)]
"""

from __future__ import annotations

import enum
import re
from collections.abc import Iterator
from typing import NamedTuple

from raytracer.core.errors import Location, SceneError

__all__ = ["Token", "TokenKind", "bad_character_message", "decode", "iter_tokens", "tokenize"]


class TokenKind(enum.Enum):
    """The kinds of token in a scene file."""

    LPAREN = "("
    RPAREN = ")"
    WORD = "word"
    STRING = "string"
    EXPR = "expression"


class Token(NamedTuple):
    """One token of a scene file.

    Attributes
    ----------
    kind : TokenKind
        What the token is.
    text : str
        ``"("`` or ``")"`` for parentheses, the word itself for a word, the text
        between the quotes for a string, and the raw text between the braces
        (comments and line breaks included) for an expression.
    where : Location
        Where the token starts (for strings and expressions: the quote or the
        opening brace).
    """

    kind: TokenKind
    text: str
    where: Location

    @property
    def inner_start(self) -> Location:
        """Where the text of a string or an expression starts (just after ``"`` or ``{``)."""
        return Location(self.where.file, self.where.line, self.where.col + 1)


# Characters that may not appear anywhere: C0 controls except tab, LF and CR,
# then DEL, C1 controls, and lone surrogates, which only a byte that was not
# UTF-8 (see decode) or a broken str can produce.
_BAD_CHARACTER = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ud800-\udfff]")
_LINE_BREAK = re.compile(r"\r\n|\r|\n")

_WORD = '[^\x00-\x20\x7f-\x9f(){}"#\ud800-\udfff]+'
# One alternative per token kind, and "other" for any single character that
# starts none of them. The possessive quantifiers in "expr" keep a '}' inside a
# comment from closing the braces by backtracking.
_SCAN = re.compile(
    r"(?P<blank>[ \t]+)"
    r"|(?P<newline>\r\n|\r|\n)"
    r"|(?P<lparen>\()"
    r"|(?P<rparen>\))"
    rf"|(?P<word>{_WORD})"
    r"|(?P<comment>#[^\r\n]*)"
    r'|(?P<string>"[^"\r\n]*")'
    r"|(?P<expr>\{(?:[^}#]++|#[^\r\n]*+)*+\})"
    r"|(?P<other>.)",
    re.DOTALL,
)
_KINDS = {
    "lparen": TokenKind.LPAREN,
    "rparen": TokenKind.RPAREN,
    "word": TokenKind.WORD,
    "string": TokenKind.STRING,
    "expr": TokenKind.EXPR,
}

_BOM = "\ufeff"


def bad_character_message(ch: str) -> str:
    r"""Say what is wrong with a character that may not appear in a scene file.

    Parameters
    ----------
    ch : str
        One character.

    Returns
    -------
    str
        A short sentence for a :class:`~raytracer.core.errors.SceneError`.

    Examples
    --------
    >>> bad_character_message("\x00")
    'unexpected control character U+0000'
    >>> bad_character_message("\udcff")
    'invalid UTF-8 byte 0xFF (scene files must be UTF-8 text)'
    """
    code = ord(ch)
    if 0xDC80 <= code <= 0xDCFF:
        # decode() maps each undecodable byte b to the lone surrogate U+DC00 + b.
        return f"invalid UTF-8 byte 0x{code - 0xDC00:02X} (scene files must be UTF-8 text)"
    if 0xD800 <= code <= 0xDFFF:
        return f"invalid character U+{code:04X} (a lone surrogate)"
    if ch == "}":
        return "unexpected '}' without a matching '{'"
    if _BAD_CHARACTER.match(ch):
        return f"unexpected control character U+{code:04X}"
    return f"unexpected character {ch!r}"


def decode(data: bytes) -> str:
    r"""Decode the bytes of a scene file, keeping bytes that are not UTF-8.

    Undecodable bytes become lone surrogates (``surrogateescape``) so that the
    tokenizer can report them at their line and column instead of failing on
    the file as a whole.

    Parameters
    ----------
    data : bytes
        The file's contents.

    Returns
    -------
    str
        The text, with a leading byte-order mark removed.

    Examples
    --------
    >>> decode(b"(G g)\xff")
    '(G g)\udcff'
    """
    text = data.decode("utf-8", errors="surrogateescape")
    return text.removeprefix(_BOM)


class _Cursor:
    """The line and the index where it starts, to turn string indices into locations."""

    __slots__ = ("file", "line", "line_start")

    def __init__(self, file: str, line_start: int) -> None:
        self.file = file
        self.line = 1
        self.line_start = line_start

    def location(self, index: int) -> Location:
        return Location(self.file, self.line, index - self.line_start + 1)

    def cross(self, text: str, start: int, end: int) -> None:
        """Move past the line breaks in ``text[start:end]``."""
        for match in _LINE_BREAK.finditer(text, start, end):
            self.line += 1
            self.line_start = match.end()

    def check(self, text: str, start: int, end: int) -> None:
        """Raise at the first character of ``text[start:end]`` that is not allowed."""
        bad = _BAD_CHARACTER.search(text, start, end)
        if bad is not None:
            self.cross(text, start, bad.start())
            raise SceneError(bad_character_message(bad.group()), self.location(bad.start()))


def _other(ch: str, where: Location) -> SceneError:
    """Build the error for a character that starts no token."""
    if ch == '"':
        return SceneError("unclosed string: a file name must end with '\"' on the same line", where)
    if ch == "{":
        return SceneError("unclosed '{' opened here", where)
    return SceneError(bad_character_message(ch), where)


def iter_tokens(text: str, file: str = "<string>") -> Iterator[Token]:
    """Split scene text into tokens, lazily.

    Parameters
    ----------
    text : str
        The scene file's text (see :func:`decode` for bytes).
    file : str
        The file name to put in every :class:`~raytracer.core.errors.Location`.

    Yields
    ------
    Token
        The tokens in file order; comments and whitespace are dropped.

    Raises
    ------
    SceneError
        At the first character that cannot start a token, at an unclosed string
        or expression, or at a character that is not allowed.
    """
    start = 1 if text.startswith(_BOM) else 0
    cursor = _Cursor(file, start)
    for match in _SCAN.finditer(text, start):
        group = match.lastgroup
        if group == "blank":
            continue
        if group == "newline":
            cursor.line += 1
            cursor.line_start = match.end()
            continue
        begin, end = match.span()
        kind = _KINDS.get(group)
        if kind is TokenKind.WORD or kind is TokenKind.LPAREN or kind is TokenKind.RPAREN:
            yield Token(kind, match.group(), cursor.location(begin))
        elif group == "comment" or kind is TokenKind.STRING:
            cursor.check(text, begin, end)
            if kind is TokenKind.STRING:
                yield Token(kind, text[begin + 1 : end - 1], cursor.location(begin))
        elif kind is TokenKind.EXPR:
            where = cursor.location(begin)
            cursor.check(text, begin, end)
            yield Token(kind, text[begin + 1 : end - 1], where)
            cursor.cross(text, begin, end)
        else:
            raise _other(match.group(), cursor.location(begin))


def tokenize(text: str, file: str = "<string>") -> list[Token]:
    r"""Split scene text into a list of tokens (see :func:`iter_tokens`).

    Parameters
    ----------
    text : str
        The scene file's text.
    file : str
        The file name to put in every location.

    Returns
    -------
    list of Token
        The tokens in file order.

    Examples
    --------
    >>> tok = tokenize('(Include m "a.obj")\r\n{1 +\n 2}')[-1]
    >>> tok.kind.name, tok.text, str(tok.where)
    ('EXPR', '1 +\n 2', '<string>:2:1')
    """
    return list(iter_tokens(text, file))
