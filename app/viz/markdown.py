"""Text that anyone may have typed (a lease holder's name, an error echoing a value), made safe to
put into the viser panel's markdown: viser renders markdown as HTML on the dashboard's origin, so
an unescaped ``<img onerror=...>`` in a holder's name would run there."""

from __future__ import annotations

import html
import re

_MARKDOWN_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")


def plain(text: object) -> str:
    """``text`` shown as itself: HTML escaped, markdown's own characters backslashed, one line."""
    escaped = html.escape(str(text), quote=True)
    return _MARKDOWN_SPECIAL.sub(r"\\\1", escaped).replace("\n", " ").replace("\r", " ")
