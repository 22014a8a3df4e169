"""The listening socket of ``mtrc serve``, bound before anything else starts, so that a busy
port ends in one line naming ``--port`` (exit 2) instead of uvicorn's traceback after the robot
and the IK worker were already started."""

from __future__ import annotations

import errno
import socket

from mtrc.errors import ConfigError


def bind_listener(host: str, port: int) -> socket.socket:
    """A TCP socket bound to ``host``:``port`` (IPv6 when ``host`` has a colon), ready for
    uvicorn (``Server.serve(sockets=...)``), with the options uvicorn itself sets.

    Raises:
        ConfigError: the port is in use, not allowed, or the host is not an address here.
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6 and host == "::":
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0)
        sock.bind((host, port))
        sock.listen(2048)
    except OSError as error:
        sock.close()
        raise ConfigError(_why(error, host, port)) from None
    sock.set_inheritable(True)
    return sock


def _why(error: OSError, host: str, port: int) -> str:
    if error.errno == errno.EADDRINUSE:
        return (
            f"port {port} on {host} is already in use (another mtrc serve?); "
            f"choose another with --port"
        )
    if error.errno == errno.EACCES:
        return f"port {port} on {host} needs privileges; choose one above 1023 with --port"
    if error.errno in (errno.EADDRNOTAVAIL, errno.EAFNOSUPPORT, errno.EINVAL):
        return f"cannot listen on {host}: not an address of this machine; check --host"
    return f"cannot listen on {host}:{port} ({error.strerror}); check --host and --port"
