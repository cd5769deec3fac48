"""MkDocs hook: the pages' math (``$...$`` inline, ``$$...$$`` on its own lines,
marked by pymdownx.arithmatex in its generic mode) typeset as MathML when the site
is built, so a page shows its formulas with no script to run and nothing to fetch
(every current browser renders MathML Core)."""

from __future__ import annotations

import html
import re

from latex2mathml.converter import convert

INLINE = re.compile(r'<span class="arithmatex">\\\((.*?)\\\)</span>', re.S)
BLOCK = re.compile(r'<div class="arithmatex">\\\[(.*?)\\\]</div>', re.S)


def _mathml(tex: str, display: str) -> str:
    return convert(html.unescape(tex).strip(), display=display)


def on_page_content(content: str, page, config, files) -> str:
    content = BLOCK.sub(lambda m: _mathml(m[1], "block"), content)
    return INLINE.sub(lambda m: _mathml(m[1], "inline"), content)
