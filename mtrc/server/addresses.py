"""Where a tablet can reach this server: the machine's interface addresses, or the configured
``server.public_url`` (docs/protocol.md "Command line": the banner and its QR code).

The interface list comes from the kernel through ``ifaddr`` (no name resolution, no traffic):
on a stock Debian/Ubuntu machine ``gethostname()`` resolves to 127.0.1.1, which no tablet can
open, while the interfaces carry the addresses the local network knows.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Iterable
from typing import Final
from urllib.parse import quote

import ifaddr

VIRTUAL_PREFIXES: Final = ("docker", "br-", "virbr", "veth", "cni", "flannel", "podman", "lxc")
"""Interfaces of containers and virtual machines on this host: listed after the others, since a
tablet on the local network reaches the machine through a real interface."""


def _usable(address: ipaddress.IPv4Address | ipaddress.IPv6Address) -> bool:
    return not (address.is_loopback or address.is_link_local or address.is_unspecified)


def interface_addresses(
    *, ipv6: bool = False, adapters: Iterable[ifaddr.Adapter] | None = None
) -> list[str]:
    """This machine's non-loopback, non-link-local addresses as URL hosts: IPv4 first (then
    IPv6 in brackets when ``ipv6``), real interfaces before virtual bridges, each once.

    Args:
        ipv6: include IPv6 addresses (the server listens on ``::``).
        adapters: the interfaces to look at (default: the kernel's list, ``ifaddr``).
    """
    found: list[tuple[int, int, str]] = []
    for adapter in adapters if adapters is not None else ifaddr.get_adapters():
        virtual = int(adapter.nice_name.startswith(VIRTUAL_PREFIXES))
        for ip in adapter.ips:
            text = ip.ip if isinstance(ip.ip, str) else ip.ip[0]
            try:
                address = ipaddress.ip_address(text.split("%")[0])
            except ValueError:
                continue
            if not _usable(address) or (address.version == 6 and not ipv6):
                continue
            host = str(address) if address.version == 4 else f"[{address}]"
            found.append((address.version, virtual, host))
    ordered = sorted(found, key=lambda item: (item[0], item[1]))  # stable: kernel order kept
    hosts: list[str] = []
    for _, _, host in ordered:
        if host not in hosts:
            hosts.append(host)
    return hosts


def addresses(host: str) -> list[str]:
    """Hosts a tablet can use to reach a server bound to ``host``: for ``0.0.0.0`` (or empty)
    this machine's IPv4 interface addresses, for ``::`` its IPv4 and IPv6 ones, then
    ``localhost``; for any other ``host``, that host itself."""
    if host not in ("0.0.0.0", "::", ""):
        return [f"[{host}]" if ":" in host else host]
    return [*interface_addresses(ipv6=host == "::"), "localhost"]


def page_urls(
    host: str, port: int, token: str, *, tls: bool = False, public_url: str | None = None
) -> list[str]:
    """The tablet page's URLs with the pairing token, the first one for the QR code:
    ``public_url`` alone when set, else one per address of ``addresses(host)``."""
    query = f"/?token={quote(token)}"
    if public_url:
        return [public_url.rstrip("/") + query]
    scheme = "https" if tls else "http"
    return [f"{scheme}://{name}:{port}{query}" for name in addresses(host)]
