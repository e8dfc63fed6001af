import pytest

from dgf_mav.errors import UrlError
from dgf_mav.link.urls import Endpoint, parse_url, parse_urls


@pytest.mark.parametrize(
    "url, fragment",
    [
        ("14540", "expected udpin://"),
        ("http://host:80", "unsupported scheme 'http'"),
        ("udpout://:14540", "needs a host"),
        ("udpin://0.0.0.0:70000", "outside 1-65535"),
        ("udpin://0.0.0.0:14550-14540", "runs backwards"),
        ("tcp://bad_host!:5760", "not an IP address or host name"),
        ("udpin://0.0.0.0:1-2000", "exceeds"),
    ],
)
def test_bad_urls_name_the_url_and_the_fix(url: str, fragment: str) -> None:
    with pytest.raises(UrlError) as err:
        parse_url(url)
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_ranges_and_mavsdk_forms() -> None:
    assert parse_url("udp://:14540") == [Endpoint("udpin", "0.0.0.0", 14540)]
    assert [e.port for e in parse_url("udpin://0.0.0.0:14540-14543")] == [14540, 14541, 14542, 14543]
    with pytest.raises(UrlError, match="given twice"):
        parse_urls(["udpin://0.0.0.0:14540-14541", "udp://:14541"])
