"""The signing key reaches the embedded mock through the environment, never its argv (ps)."""
import asyncio
import socket
from pathlib import Path

from dgf_mav.flight.embedded import EmbeddedSwarm
from dgf_mav.link.codec import MavCodec, SigningConfig

ROOT = Path(__file__).resolve().parents[2]
KEY = "5a" * 32


async def test_embedded_mock_gets_the_key_without_putting_it_on_its_command_line():
    async with EmbeddedSwarm(ROOT / "missions" / "two_holes.yaml", 1, signing_key=KEY) as swarm:
        cmdline = Path(f"/proc/{swarm.process.pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        assert KEY not in cmdline and "--signing-key" not in cmdline
        # ... and the mock really signs with it: its telemetry decodes only with the key.
        port = swarm.endpoints[0].port
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", port))
        sock.setblocking(False)
        loop = asyncio.get_running_loop()
        good = MavCodec(sysid=255, compid=190, signing=SigningConfig.from_hex(KEY))
        plain = MavCodec(sysid=255, compid=190, signing=SigningConfig.from_hex("11" * 32))
        decoded = rejected = 0
        try:
            async with asyncio.timeout(20):
                while decoded < 5:
                    data = await loop.sock_recv(sock, 4096)
                    decoded += len(good.decode(data))
                    rejected += 0 if plain.decode(data) else 1
        finally:
            sock.close()
        assert decoded >= 5 and rejected >= 5
