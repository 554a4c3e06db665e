"""Drag moves reach the studio page at once, each position once (``web/static/pointer_forward.js``), in
Debian chromium.

While a button is held, the page's listeners get every mouse position as a re-dispatched (untrusted)
pointermove as soon as chromium reports the raw input, and the frame-aligned (trusted) pointermove with the
same position is dropped; without a button, moves are chromium's own, unchanged.
"""

from __future__ import annotations

from typing import Any

import pytest

pytestmark = [pytest.mark.e2e]

#: Every pointermove the page's listeners see (window, bubbling: after the script's capture listener).
LOG_JS = """() => {
  window.__moves = [];
  window.addEventListener('pointermove', (e) => window.__moves.push([e.isTrusted, e.clientX, e.clientY, e.buttons]));
}"""
#: Points on the 3D view, left of the GUI panel, px.
PATH = [(300 + 15 * k, 420 + 5 * k) for k in range(6)]


def _moves(page: Any) -> list[tuple[bool, float, float, int]]:
    return [tuple(m) for m in page.evaluate("window.__moves")]


def test_each_dragged_position_reaches_the_page_once_and_hover_moves_are_unchanged(open_studio: Any) -> None:
    page = open_studio()
    assert page.evaluate("'onpointerrawupdate' in window"), "chromium on 127.0.0.1 (a secure context) has it"
    page.evaluate(LOG_JS)
    page.mouse.move(*PATH[0])
    page.mouse.down()
    for x, y in PATH[1:]:
        page.mouse.move(x, y)
        page.wait_for_timeout(150)  # a frame or more: the frame-aligned move of this position comes too
    page.mouse.up()
    dragged = [m for m in _moves(page) if m[3] != 0]
    assert [(x, y) for _, x, y, _ in dragged] == PATH[1:], "each position once, in order"
    assert not any(trusted for trusted, *_ in dragged), "all came from the raw updates, none twice"

    page.evaluate("window.__moves = []")
    hover = [(700, 300), (720, 310)]
    for x, y in hover:
        page.mouse.move(x, y)
        page.wait_for_timeout(150)
    moves = _moves(page)
    assert [(x, y) for _, x, y, _ in moves] == hover and all(trusted for trusted, *_ in moves)
