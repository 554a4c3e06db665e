"""User strings as text in the studio's markdown and HTML.

viser renders ``add_markdown`` content as markdown *with raw HTML* and ``add_html`` content as HTML, so a
line-type name such as ``<iframe srcdoc=...>`` would run script in the studio's origin. :func:`as_text` is
the one escape every user-supplied string (names, notes, error messages) goes through before it is put
into markdown or HTML.
"""

from __future__ import annotations

#: Characters that mean something in HTML or in markdown (CommonMark's ASCII punctuation that can start
#: or end markup). Each becomes a numeric character reference: CommonMark treats references as literal
#: text, never as markup, and HTML shows them as the character, so one escape serves both contexts.
_SPECIAL = frozenset("&<>\"'`\\*_{}[]()#+-.!|~:=/$@^%")


def as_text(value: object) -> str:
    """``value`` as a string that markdown and HTML both show verbatim (one line).

    Args:
        value: anything; ``str(value)`` is escaped.

    Returns:
        The text with every markup character as a ``&#N;`` reference and line breaks (which would start
        new markdown blocks) as spaces. Plain letters, digits and spaces are unchanged.
    """
    text = str(value).replace("\r\n", " ").replace("\n", " ").replace("\r", " ")
    return "".join(f"&#{ord(ch)};" if ch in _SPECIAL else ch for ch in text)
