"""``as_text``: any string comes out as inert text for both markdown and HTML."""

from __future__ import annotations

import html

from hypothesis import given
from hypothesis import strategies as st

from web.text import as_text

MARKUP = set("<>&\"'`*_[]()#|\\!~")


@given(st.text())
def test_output_has_no_markup_characters_and_decodes_back_to_the_input(value):
    escaped = as_text(value)
    # Only the references' own '&', '#', ';' remain; no character that could open a tag or markdown.
    assert not (set(escaped.replace("&#", "").replace(";", "")) & (MARKUP - {"#"}))
    assert "\n" not in escaped and "\r" not in escaped
    assert html.unescape(escaped) == value.replace("\r\n", " ").replace("\n", " ").replace("\r", " ")


@given(st.text(alphabet="abcdefghijklmnopqrstuvwxyz ABC0123456789", max_size=50))
def test_plain_words_are_unchanged(value):
    assert as_text(value) == value


def test_the_reported_payload_becomes_text():
    escaped = as_text('<iframe srcdoc="<script>top.document.title=1</script>">')
    assert "<" not in escaped and ">" not in escaped and '"' not in escaped
    assert as_text("[x](javascript:alert(1))").count("&#") == 7
    assert as_text(ValueError("bad *name*")) == "bad &#42;name&#42;"
