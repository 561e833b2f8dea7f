"""Who may use the dashboard (monitor/dashboard.py): the rules, without a server."""

import pytest

from fleet.monitor.dashboard import check_access, command_number, is_loopback
from fleet.wire.errors import ConfigError


def test_a_dashboard_that_takes_commands_needs_a_token():
    check_access("127.0.0.1", "x" * 16, read_only=False)
    with pytest.raises(ConfigError, match="needs a token"):
        check_access("127.0.0.1", None, read_only=False)
    with pytest.raises(ConfigError, match="at least 16"):
        check_access("127.0.0.1", "short", read_only=False)


def test_open_read_only_viewing_is_for_loopback_only():
    check_access("127.0.0.1", None, read_only=True)
    check_access("::1", None, read_only=True)
    with pytest.raises(ConfigError, match="needs a token"):
        check_access("0.0.0.0", None, read_only=True)
    check_access("0.0.0.0", "y" * 20, read_only=True)
    assert is_loopback("localhost") and not is_loopback("10.0.0.5") and not is_loopback("example.org")


@pytest.mark.parametrize(
    "typ,v",
    [(int, 1e999), (int, -1), (int, 2.5), (float, float("nan")), (float, 1e30), (int, True), (float, "x")],
)
def test_command_values_from_a_page_are_finite_and_sane(typ, v):
    # issue 13, item 6: an id of 1e999 raised an OverflowError that nobody caught
    with pytest.raises((ValueError, TypeError, OverflowError)):
        command_number(typ, v)
    assert command_number(int, 3.0) == 3 and command_number(float, "2.5") == 2.5


@pytest.mark.parametrize("host", ["127.0.0.1", "::1"])
def test_every_answer_carries_the_security_headers_and_the_address_is_a_url(host):
    # aiohttp's own 404 and 405 once went out without the Content-Security-Policy, and an
    # IPv6 address was printed as http://::1:PORT
    import urllib.error
    import urllib.request

    from fleet.monitor.dashboard import Dashboard

    d = Dashboard(lambda: {}, lambda c: {"ok": True}, lambda aid: None, host=host, port=0, token="t" * 16)
    from fleet.wire.errors import ConfigError

    try:
        page = d.start()
    except ConfigError as e:  # (a machine without IPv6 on loopback)
        pytest.skip(f"cannot listen on {host}: {e}")
    try:
        url = d.url
        assert page.startswith(url + "/?token=") and url.startswith(
            "http://[::1]:" if host == "::1" else "http://127.0.0.1:"
        )
        for path, code in (("/static/nothing-here.js", 404), ("/", 200)):
            try:
                with urllib.request.urlopen(url + path, timeout=5) as r:
                    status, headers = r.status, r.headers
            except urllib.error.HTTPError as e:
                status, headers = e.code, e.headers
            assert status == code and "default-src" in headers.get("Content-Security-Policy", ""), (
                path,
                status,
            )
    finally:
        d.stop()


def test_a_deeply_nested_message_on_the_websocket_is_counted_and_the_page_goes_on():
    # 30,000 nested lists once raised RecursionError in the page's handler
    import asyncio

    import aiohttp

    from fleet.monitor.dashboard import Dashboard

    d = Dashboard(
        lambda: {},
        lambda c: {"ok": True, "echo": c.get("cmd")},
        lambda aid: None,
        host="127.0.0.1",
        port=0,
        token="t" * 16,
    )
    d.start()

    async def main():
        async with aiohttp.ClientSession() as s:
            async with s.ws_connect(d.url.replace("http", "ws") + "/ws?token=" + "t" * 16) as ws:
                await ws.send_str("[" * 30_000 + "]" * 30_000)
                await ws.send_json({"type": "command", "cmd": "pause"})
                while True:
                    m = await ws.receive_json(timeout=10)
                    if m.get("type") == "reply":
                        return m

    try:
        reply = asyncio.run(main())
    finally:
        d.stop()
    assert reply["ok"] and d.bad_messages == 1
