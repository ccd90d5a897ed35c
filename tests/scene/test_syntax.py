"""Tests of :mod:`raytracer.scene.syntax`: the reader toolkit below the parser."""

from __future__ import annotations

from raytracer.core.errors import Location
from raytracer.scene.lexer import Token, TokenKind
from raytracer.scene.syntax import MATERIAL, ONE, RGB, Arity, Node, Sub, where


def at(col: int) -> Location:
    return Location("t.scd", 1, col)


def test_where_is_a_tokens_own_place_or_a_lists_opening():
    token = Token(TokenKind.WORD, "radius", at(5))
    node = Node(at(2), [token])
    assert where(token) == at(5) and where(node) == at(2)


def test_a_sub_command_is_located_at_its_first_value_else_at_its_list():
    node = Node(at(10))
    value = Token(TokenKind.WORD, "2", at(18))
    assert Sub(node, "radius", (2.0,), (value,)).where == at(18)
    assert Sub(node, "open", (), ()).where == at(10)


def test_arities_say_how_they_are_written():
    assert RGB.usage("color") == "(color r g b)" and (RGB.low, RGB.high) == (3, 3)
    assert ONE.usage("n") == "(n x)"
    assert MATERIAL["material"].name and MATERIAL["material"].usage("material") == "(material m)"
    assert Arity("x y z", 3, 3).bounded
