"""What ``mtrc serve`` prints at start-up: the page's addresses with the token, and a QR code."""

from __future__ import annotations

import io
import sys
from typing import TextIO

from mtrc.server.addresses import addresses

__all__ = ["addresses", "print_banner", "qr_text"]


def qr_text(data: str) -> str:
    """``data`` as a QR code drawn with block characters (for a terminal)."""
    import qrcode

    code = qrcode.QRCode(border=1, error_correction=qrcode.constants.ERROR_CORRECT_L)
    code.add_data(data)
    code.make(fit=True)
    out = io.StringIO()
    code.print_ascii(out=out, invert=True)
    return out.getvalue()


def print_banner(urls: list[str], *, viewer: bool, out: TextIO | None = None) -> None:
    """Print the page's addresses (the first as a QR code) and how to stop the server."""
    stream = out or sys.stdout
    if not urls:
        return
    lines = ["", "mtrc is running. Open this page on the tablet (it carries the pairing token):"]
    lines += [f"  {url}" for url in urls]
    if viewer:
        first = urls[0].replace("/?token=", "/viewer/?token=", 1)
        lines += ["The 3D view alone, e.g. on a second screen:", f"  {first}"]
    lines += ["", qr_text(urls[0]), "Ctrl-C stops the robot and the server.", ""]
    stream.write("\n".join(lines))
    stream.flush()
