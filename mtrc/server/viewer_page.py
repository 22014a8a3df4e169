"""viser's client page as the server hands it out: with the page's pacing script first.

``/viewer/`` serves the client that came with the installed viser (its websocket must match
the server's version), with one addition at the start of its ``<head>``: ``web/viewer-pace.js``,
which limits the frame rate and pixel ratio of the view while it is embedded in the tablet page
(it shares the page's main thread; see that file). The view opened alone runs as viser made it.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Final

PACE_SCRIPT: Final = '<script src="/static/viewer-pace.js"></script>'


@functools.cache
def viewer_client_html() -> str:
    """viser's ``client/build/index.html`` with ``PACE_SCRIPT`` first in its head."""
    import viser

    client = Path(viser.__file__).parent / "client" / "build" / "index.html"
    text = client.read_text(encoding="utf-8")
    return text.replace("<head>", "<head>" + PACE_SCRIPT, 1)
