from __future__ import annotations

import pytest

from dgf_mav.errors import UrlError
from dgf_mav.mqtt import BadCommand, parse_broker_url, parse_command


def test_plain_url_defaults_to_1883_without_credentials() -> None:
    url = parse_broker_url("mqtt://broker.local")
    assert (url.host, url.port, url.username, url.password, url.tls) == ("broker.local", 1883, None, None, False)
    assert url.ssl_context() is None


def test_credentials_are_percent_decoded_and_kept_out_of_repr() -> None:
    url = parse_broker_url("mqtt://pilot:p%40ss%3Aword@10.0.0.2:1884")
    assert (url.username, url.password, url.port) == ("pilot", "p@ss:word", 1884)
    assert "p@ss" not in repr(url) and "p@ss" not in url.display


def test_mqtts_defaults_to_8883_and_builds_a_verifying_context() -> None:
    url = parse_broker_url("mqtts://user:pw@example.org")
    assert (url.port, url.tls) == (8883, True)
    context = url.ssl_context()
    assert context is not None and context.check_hostname


def test_insecure_tls_turns_off_host_name_checks() -> None:
    context = parse_broker_url("mqtts://example.org?insecure=1").ssl_context()
    assert context is not None and not context.check_hostname


@pytest.mark.parametrize("bad", [
    "tcp://host:1883", "host:1883", "mqtt://", "mqtt://host:99999", "mqtt://host:abc",
    "mqtt://host/path", "mqtt://host?colour=red", "mqtt://host?ca=/x.pem", "",
])
def test_bad_urls_raise_one_line_url_errors(bad: str) -> None:
    with pytest.raises(UrlError) as err:
        parse_broker_url(bad)
    assert "\n" not in str(err.value)


def test_bad_url_message_does_not_leak_the_password() -> None:
    with pytest.raises(UrlError) as err:
        parse_broker_url("ftp://pilot:hunter2@host")
    assert "hunter2" not in str(err.value)


@pytest.mark.parametrize("payload,name", [
    (b"pause", "pause"), (b" Resume\n", "resume"), (b'{"cmd": "abort"}', "abort"), ("LAND", "land"),
    (b'{"cmd": "pause", "by": "ops"}', "pause"),
])
def test_valid_commands(payload: bytes | str, name: str) -> None:
    assert parse_command(payload) == name


@pytest.mark.parametrize("payload", [
    b"", None, b"jump", b"{not json", b'{"cmd": 3}', b'["pause"]', b"\xff\xfe", b"p" * 2000, b'"pause',
])
def test_malformed_commands_are_rejected(payload: bytes | None) -> None:
    with pytest.raises(BadCommand):
        parse_command(payload)
