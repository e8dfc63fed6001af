import asyncio

from dgf_mav.link.codec import MavCodec
from dgf_mav.link.transport import FrameReassembler, TcpTransport, UdpTransport
from dgf_mav.link.urls import Endpoint


def _frames(n: int) -> list[bytes]:
    c = MavCodec(sysid=1, compid=1)
    return [c.encode(c.mav.local_position_ned_encode(k, k, 0, 0, 0, 0, 0)) for k in range(n)]


def test_stream_is_cut_into_frames_across_reads_and_junk() -> None:
    got: list[bytes] = []
    r = FrameReassembler(got.append)
    frames = _frames(3)
    stream = b"\x00junk" + frames[0] + frames[1] + b"\x17" + frames[2]
    for k in range(0, len(stream), 7):  # arbitrary TCP read boundaries
        r.feed(stream[k:k + 7])
    assert got == frames


async def test_udpin_learns_its_peer_and_answers_it() -> None:
    got: list[bytes] = []
    ch = await UdpTransport().open(Endpoint("udpin", "127.0.0.1", 0), got.append)
    port = ch.sock_transport.get_extra_info("sockname")[1]
    replies: list[bytes] = []
    loop = asyncio.get_running_loop()

    class Peer(asyncio.DatagramProtocol):
        def datagram_received(self, data, addr):
            replies.append(data)

    peer, _ = await loop.create_datagram_endpoint(Peer, local_addr=("127.0.0.1", 0))
    ch.send(b"before")  # no peer yet: counted, not sent
    assert ch.unsent == 1 and not ch.peer_known
    peer.sendto(b"hello", ("127.0.0.1", port))
    for _ in range(100):
        if got:
            break
        await asyncio.sleep(0.01)
    assert got == [b"hello"] and ch.peer_known
    ch.send(b"answer")
    for _ in range(100):
        if replies:
            break
        await asyncio.sleep(0.01)
    assert replies == [b"answer"]
    peer.close()
    ch.close()


async def test_tcp_client_delivers_whole_frames() -> None:
    frames = _frames(2)

    async def serve(reader, writer):
        writer.write(frames[0][:5])
        await writer.drain()
        await asyncio.sleep(0.02)
        writer.write(frames[0][5:] + frames[1])
        await writer.drain()

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    got: list[bytes] = []
    ch = await TcpTransport().open(Endpoint("tcp", "127.0.0.1", port), got.append)
    for _ in range(200):
        if len(got) == 2:
            break
        await asyncio.sleep(0.01)
    assert got == frames
    ch.close()
    server.close()
