"""Tests of the scene-file tokenizer: kinds, texts, locations and bad input."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from raytracer.core.errors import Location, SceneError
from raytracer.scene.lexer import Token, TokenKind, decode, iter_tokens, tokenize

K = TokenKind


def summary(text, file="f.scd"):
    return [(tok.kind, tok.text, tok.where.line, tok.where.col) for tok in tokenize(text, file)]


def lex_error(text):
    with pytest.raises(SceneError) as info:
        tokenize(text, "f.scd")
    return info.value


# --------------------------------------------------------------------------
# Tokens and locations


def test_simple_command():
    assert summary("(Sphere s1 (radius 2.5))") == [
        (K.LPAREN, "(", 1, 1),
        (K.WORD, "Sphere", 1, 2),
        (K.WORD, "s1", 1, 9),
        (K.LPAREN, "(", 1, 12),
        (K.WORD, "radius", 1, 13),
        (K.WORD, "2.5", 1, 20),
        (K.RPAREN, ")", 1, 23),
        (K.RPAREN, ")", 1, 24),
    ]


def test_locations_carry_the_file_name():
    (tok,) = tokenize("abc", "dir/scene.scd")
    assert tok.where == Location("dir/scene.scd", 1, 1)
    assert str(tok.where) == "dir/scene.scd:1:1"


def test_default_file_name():
    (tok,) = tokenize("abc")
    assert tok.where.file == "<string>"


def test_words_stop_at_delimiters():
    assert [(t.kind, t.text) for t in tokenize('a(b)c"d"e{f}g#h')] == [
        (K.WORD, "a"),
        (K.LPAREN, "("),
        (K.WORD, "b"),
        (K.RPAREN, ")"),
        (K.WORD, "c"),
        (K.STRING, "d"),
        (K.WORD, "e"),
        (K.EXPR, "f"),
        (K.WORD, "g"),
    ]


def test_words_keep_any_other_character():
    # Validating names and numbers is the parser's job, not the tokenizer's.
    assert [t.text for t in tokenize("-.5e3 a-b 1,5 0x10 é€ a.b")] == [
        "-.5e3",
        "a-b",
        "1,5",
        "0x10",
        "é€",
        "a.b",
    ]


def test_lf_crlf_and_lone_cr_each_end_a_line():
    assert summary("a\nb\r\nc\rd\n\n  e") == [
        (K.WORD, "a", 1, 1),
        (K.WORD, "b", 2, 1),
        (K.WORD, "c", 3, 1),
        (K.WORD, "d", 4, 1),
        (K.WORD, "e", 6, 3),
    ]


def test_crlf_is_one_line_break_not_two():
    assert summary("(a\r\n\r\n b)")[-2:] == [(K.WORD, "b", 3, 2), (K.RPAREN, ")", 3, 3)]


def test_tab_is_one_column():
    assert summary("\ta\t\tb") == [(K.WORD, "a", 1, 2), (K.WORD, "b", 1, 5)]


def test_columns_count_characters_not_bytes():
    assert summary("é€ (")[-1] == (K.LPAREN, "(", 1, 4)


def test_byte_order_mark_is_skipped():
    assert summary("\ufeff(a") == [(K.LPAREN, "(", 1, 1), (K.WORD, "a", 1, 2)]
    assert decode(b"\xef\xbb\xbf(a") == "(a"


def test_empty_and_blank_text():
    assert tokenize("") == []
    assert tokenize(" \t\r\n\n ") == []


def test_iter_tokens_is_lazy():
    tokens = iter_tokens("(a) }")
    assert next(tokens).kind is K.LPAREN  # the stray '}' is not reached yet
    with pytest.raises(SceneError):
        list(tokens)


def test_tokens_are_immutable():
    tok = tokenize("a")[0]
    assert isinstance(tok, Token)
    with pytest.raises(AttributeError):
        tok.text = "b"


# --------------------------------------------------------------------------
# Comments


def test_comment_runs_to_end_of_line():
    assert summary("(a # b ) c\n d)") == [
        (K.LPAREN, "(", 1, 1),
        (K.WORD, "a", 1, 2),
        (K.WORD, "d", 2, 2),
        (K.RPAREN, ")", 2, 3),
    ]


def test_comment_ends_at_crlf_and_cr():
    assert [t.text for t in tokenize("a #x\r\nb #y\rc #z")] == ["a", "b", "c"]


def test_comment_right_after_a_word():
    assert [t.text for t in tokenize("abc#def")] == ["abc"]


def test_comment_holding_quotes_braces_and_parens():
    assert tokenize('# "unclosed { } ( ((') == []


def test_comment_inside_braces_may_hold_a_closing_brace():
    (tok,) = tokenize("{1 # } not the end\n + 2}")
    assert tok.kind is K.EXPR
    assert tok.text == "1 # } not the end\n + 2"


def test_comment_inside_braces_at_end_leaves_them_unclosed():
    err = lex_error("(a {1 # }\n")
    assert err.message == "unclosed '{' opened here"
    assert err.where == Location("f.scd", 1, 4)


def test_hash_inside_a_string_is_not_a_comment():
    (tok,) = tokenize('"a#b.obj"')
    assert tok.text == "a#b.obj"


# --------------------------------------------------------------------------
# Strings and expressions


def test_string_token():
    assert summary(' "meshes/teapot.obj" ') == [(K.STRING, "meshes/teapot.obj", 1, 2)]


def test_empty_string():
    assert summary('""') == [(K.STRING, "", 1, 1)]


def test_string_may_hold_parens_braces_and_spaces():
    assert tokenize('"a (b) {c} d"')[0].text == "a (b) {c} d"


def test_string_has_no_escapes():
    # A backslash is an ordinary character, so the string ends at the next quote.
    assert [t.text for t in tokenize(r'"a\" b')] == ["a\\", "b"]


@pytest.mark.parametrize("text", ['"abc', '(x "abc\n")', '"abc\r\n"'])
def test_unclosed_string(text):
    err = lex_error(text)
    assert err.message.startswith("unclosed string")
    assert err.where.line == 1
    assert err.where.col == text.index('"') + 1


def test_expression_token_keeps_raw_text():
    (tok,) = tokenize("{ 2 * t }")
    assert (tok.kind, tok.text, tok.where) == (K.EXPR, " 2 * t ", Location("<string>", 1, 1))
    assert tok.inner_start == Location("<string>", 1, 2)


def test_expression_across_lines_moves_the_location_on():
    tokens = tokenize("(a {1 +\r\n 2\n} b)")
    assert [(t.kind, t.where.line, t.where.col) for t in tokens] == [
        (K.LPAREN, 1, 1),
        (K.WORD, 1, 2),
        (K.EXPR, 1, 4),
        (K.WORD, 3, 3),
        (K.RPAREN, 3, 4),
    ]
    assert tokens[2].text == "1 +\r\n 2\n"


def test_empty_expression_token():
    assert tokenize("{}")[0].text == ""


def test_unclosed_expression():
    err = lex_error("(a\n  {1 + 2)")
    assert err.message == "unclosed '{' opened here"
    assert err.where == Location("f.scd", 2, 3)


# --------------------------------------------------------------------------
# Unexpected characters


def test_stray_closing_brace():
    err = lex_error("(a\r\n b})")
    assert err.message == "unexpected '}' without a matching '{'"
    assert err.where == Location("f.scd", 2, 3)


@pytest.mark.parametrize(
    ("ch", "name"),
    [
        ("\x00", "U+0000"),
        ("\x07", "U+0007"),
        ("\x0c", "U+000C"),
        ("\x7f", "U+007F"),
        ("\x85", "U+0085"),
    ],
)
def test_control_characters(ch, name):
    err = lex_error(f"(a\n b{ch}c)")
    assert err.message == f"unexpected control character {name}"
    assert err.where == Location("f.scd", 2, 3)


@pytest.mark.parametrize(
    ("text", "line", "col"),
    [
        ("(a # comment \x01\n)", 1, 14),
        ('(a "x\x01y")', 1, 6),
        ("(a {1 +\n \x01})", 2, 2),
        ("(a {1 # c\x01\n})", 1, 10),
    ],
)
def test_control_characters_in_comments_strings_and_expressions(text, line, col):
    err = lex_error(text)
    assert err.message == "unexpected control character U+0001"
    assert (err.where.line, err.where.col) == (line, col)


def test_lone_surrogate_in_text():
    err = lex_error("a \ud800")
    assert err.message == "invalid character U+D800 (a lone surrogate)"
    assert err.where.col == 3


@pytest.mark.parametrize(
    ("data", "line", "col", "byte"),
    [
        (b"(Sphere s\xff)", 1, 10, "0xFF"),
        (b"(a)\r\n(\xe9t\xe9)", 2, 2, "0xE9"),
        (b"(a)\n# caf\xe9\n", 2, 6, "0xE9"),
        (b'(Include m "\xc3.obj")', 1, 13, "0xC3"),  # a truncated two-byte sequence
        (b"\xc3\xa9\xc3\xa9 \x80", 1, 4, "0x80"),  # columns count the decoded characters
        (b"{1 +\n\xfe}", 2, 1, "0xFE"),
    ],
)
def test_bytes_that_are_not_utf8_are_reported_where_they_are(data, line, col, byte):
    with pytest.raises(SceneError) as info:
        tokenize(decode(data), "f.scd")
    assert info.value.message == f"invalid UTF-8 byte {byte} (scene files must be UTF-8 text)"
    assert info.value.where == Location("f.scd", line, col)


def test_valid_utf8_decodes_unchanged():
    assert decode("(Material café)".encode()) == "(Material café)"


# --------------------------------------------------------------------------
# Property: tokens joined by any separators come back with their positions

_word = st.text(alphabet="abcXYZ019_.+-é", min_size=1, max_size=6)
_string = st.text(alphabet="ab /.(){}#", max_size=6).map(lambda s: '"' + s + '"')
_expr = st.text(alphabet="12+*t \n\r#", max_size=8).map(lambda s: "{" + s.replace("#", "") + "}")
_piece = st.one_of(st.sampled_from(["(", ")"]), _word, _string, _expr)
_separator = st.sampled_from([" ", "\t", "\n", "\r\n", "\r", "  ", " # note ( } \n", "#x\r\n"])


@given(st.lists(st.tuples(_separator, _piece), max_size=20), _separator)
def test_tokens_round_trip_with_positions(pairs, tail):
    text = ""
    expected = []
    for separator, piece in pairs:
        text += separator
        lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        line, col = len(lines), len(lines[-1]) + 1
        text += piece
        if piece in "()":
            kind = K.LPAREN if piece == "(" else K.RPAREN
            expected.append((kind, piece, line, col))
        elif piece.startswith('"'):
            expected.append((K.STRING, piece[1:-1], line, col))
        elif piece.startswith("{"):
            expected.append((K.EXPR, piece[1:-1], line, col))
        else:
            expected.append((K.WORD, piece, line, col))
    text += tail
    assert summary(text) == expected
