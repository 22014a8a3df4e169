"""What the person running `mtrc serve` sees: the banner's addresses (the machine's interfaces,
or `server.public_url`), and the operator log on stderr, one line per connection, lease change,
interlock drop with its cause, IK failure streak; never the pairing token."""

from __future__ import annotations

import logging
from pathlib import Path

import ifaddr
import pytest
from socket_harness import mtrc_serve, page_on, wait_for

from mtrc.config import load_settings
from mtrc.errors import ConfigError
from mtrc.server import oplog
from mtrc.server.addresses import addresses, interface_addresses, page_urls

TOKEN = "operator-log-token-4711"
PUBLIC = "http://lab-pc.local:8000"


def test_the_operator_log_names_connections_leases_and_each_interlock_drop(
    tmp_path: Path,
) -> None:
    """A page connects, takes the lease, lets its heartbeats lapse, releases the interlock and
    finally closes its socket while holding it: each shows as one line on stderr with its cause,
    and the token appears nowhere in it; the banner shows `server.public_url`."""
    with mtrc_serve(tmp_path, TOKEN, MTRC_SERVER__PUBLIC_URL=PUBLIC) as (port, out, err):
        with page_on(port, TOKEN) as page:
            page.take_control()
            page.engage()
            page.stop_beating()  # heartbeats lapse: the watchdog drops the interlock
            page.wait_state(lambda s: not s["interlock"], "dropped by the watchdog")
            page.engage()
            page.stop_beating()
            page.send("interlock", engaged=False)
            page.wait_state(lambda s: not s["interlock"], "released")
            page.engage()
        assert wait_for(lambda: "socket closed" in err.read_text())
    log = err.read_text()
    banner = out.read_text()
    assert TOKEN not in log
    for expected in [
        "session 1 connected from 127.0.0.1:",
        "as observer",
        "controller lease: session 1 granted",
        "interlock dropped: heartbeat timeout",
        "interlock dropped: released by the controller",
        "interlock dropped: the controller's socket closed",
        "session 1 from 127.0.0.1:",
    ]:
        assert expected in log, f"{expected!r} not in the operator log:\n{log}"
    assert f"{PUBLIC}/?token={TOKEN}" in banner
    assert f"127.0.0.1:{port}" not in banner


def test_an_ik_failure_streak_is_one_line_and_its_end_another(
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO, logger="mtrc.operator")
    streak = oplog.IKStreak()
    failed = {"ok": False, "error_code": 1, "detail": "the arm cannot reach that far"}
    for _ in range(10):
        streak.note(failed)
    streak.note({"ok": True, "error_code": 0})
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2
    assert "IK failing" in lines[0] and "cannot reach" in lines[0]
    assert "after 10 failures" in lines[1]


# --------------------------------------------------------------------------------------------
# The banner's addresses


def _adapter(name: str, *ips: str | tuple[tuple[str, int, int], int]) -> ifaddr.Adapter:
    made = []
    for ip in ips:
        if isinstance(ip, str):
            made.append(ifaddr.IP(ip, 24, name))
        else:
            made.append(ifaddr.IP(ip[0], ip[1], name))
    return ifaddr.Adapter(name, name, made)


ADAPTERS = [
    _adapter("lo", "127.0.0.1", (("::1", 0, 0), 128)),
    _adapter("docker0", "172.17.0.1"),
    _adapter("wlan0", "192.168.1.23", (("fe80::1", 0, 3), 64), (("2001:db8::5", 0, 0), 64)),
    _adapter("eth1", "169.254.3.4", "10.0.0.7"),
]


def test_interface_addresses_put_real_interfaces_first_and_skip_loopback_and_link_local() -> None:
    assert interface_addresses(adapters=ADAPTERS) == ["192.168.1.23", "10.0.0.7", "172.17.0.1"]
    with_v6 = interface_addresses(ipv6=True, adapters=ADAPTERS)
    assert with_v6 == ["192.168.1.23", "10.0.0.7", "172.17.0.1", "[2001:db8::5]"]


def test_the_first_page_url_is_a_non_loopback_address_of_this_machine() -> None:
    """On this machine (whatever its network), the banner's first URL, the QR code's, is one
    of its interface addresses when it has any, never 127.0.1.1 from the host name."""
    hosts = addresses("0.0.0.0")
    assert hosts[-1] == "localhost" and "127.0.1.1" not in hosts
    real = interface_addresses()
    assert hosts[:-1] == real
    urls = page_urls("0.0.0.0", 8000, "tok en")
    assert urls[0] == f"http://{hosts[0]}:8000/?token=tok%20en"


def test_public_url_replaces_the_interface_addresses() -> None:
    assert page_urls("0.0.0.0", 8000, "t", public_url=PUBLIC + "/") == [f"{PUBLIC}/?token=t"]
    assert page_urls("127.0.0.1", 9000, "t", tls=True) == ["https://127.0.0.1:9000/?token=t"]
    with pytest.raises(ConfigError, match=r"server\.public_url"):
        load_settings(**{"server.public_url": "lab-pc.local:8000"})
    assert load_settings(**{"server.public_url": PUBLIC + "/"}).server.public_url == PUBLIC
