"""The bench's HTTP clients read what httpx reads, keep their connection, and
read chunked bodies and closed connections right."""

import asyncio
from concurrent.futures import ThreadPoolExecutor

import pytest

from factories import FAST, Server
from prefpolicy.bench.load_client import Connection, HTTPError


def run(coroutine):
    # On a thread of its own: a test before may have left this thread's loop running.
    with ThreadPoolExecutor(1) as thread:
        return thread.submit(asyncio.run, coroutine).result()


async def _relay(port: int):
    """A loopback relay to ``port`` that lists the connections it is given."""
    accepted = []

    async def pipe(reader, writer):
        try:
            while data := await reader.read(65536):
                writer.write(data)
                await writer.drain()
        finally:
            writer.close()

    async def handle(reader, writer):
        accepted.append(writer.get_extra_info("peername"))
        upstream_reader, upstream_writer = await asyncio.open_connection("127.0.0.1", port)
        await asyncio.gather(pipe(reader, upstream_writer), pipe(upstream_reader, writer),
                             return_exceptions=True)

    relay = await asyncio.start_server(handle, "127.0.0.1", 0)
    return relay, relay.sockets[0].getsockname()[1], accepted


def test_a_client_reads_the_server_as_httpx_does_on_one_connection(tmp_path):
    server = Server(f"sqlite:///{tmp_path / 'client.sqlite'}", tmp_path)
    try:
        async def session():
            relay, port, accepted = await _relay(server.port)
            http = Connection("127.0.0.1", port, {"Authorization": f"Bearer {server.token}"})
            created = await http.request("POST", "/api/sessions",
                                         {"name": "client", "seed": 3, "settings": FAST})
            sid = created.json()["id"]
            query = await http.request("GET", f"/api/sessions/{sid}/query")
            missing = await http.request("GET", "/api/sessions/nosuch/query")
            await http.close()
            relay.close()
            return created, sid, query, missing, accepted

        created, sid, query, missing, accepted = run(session())
        assert len(accepted) == 1  # one connection for all three
        assert created.status == 201 and query.status == 200 and missing.status == 404
        with server.client() as http:
            assert query.json() == http.get(f"/api/sessions/{sid}/query").json()
            assert missing.json() == http.get("/api/sessions/nosuch/query").json()
    finally:
        server.stop()


async def _serve(replies: list[bytes]):
    """A loopback server that answers each request with the next reply, closing the
    connection after a reply that says ``Connection: close`` (or ends the list)."""
    replies, accepted = list(replies), []

    async def handle(reader, writer):
        accepted.append(writer.get_extra_info("peername"))
        while replies:
            head = await reader.readuntil(b"\r\n\r\n")
            for line in head.split(b"\r\n"):
                name, _, value = line.partition(b":")
                if name.strip().lower() == b"content-length":
                    await reader.readexactly(int(value))
            reply = replies.pop(0)
            writer.write(reply)
            await writer.drain()
            if b"Connection: close" in reply:
                break
        writer.close()

    server = await asyncio.start_server(handle, "127.0.0.1", 0)
    return server, server.sockets[0].getsockname()[1], accepted


def test_chunked_bodies_and_closed_connections():
    async def talk():
        server, port, accepted = await _serve([
            b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n"
            b"4\r\n{\"a\"\r\n3;ext=1\r\n: 1\r\n1\r\n}\r\n0\r\n\r\n",
            b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 2\r\nConnection: close\r\n"
            b"\r\n{}",
            b"HTTP/1.1 200 OK\r\nContent-Length: 8\r\n\r\n{\"b\": 2}"])
        http = Connection("127.0.0.1", port)
        first = await http.request("GET", "/")
        second = await http.request("POST", "/", {"x": 1})
        connections = len(accepted)
        third = await http.request("GET", "/")  # on a new connection, as the server closed
        await http.close()
        server.close()
        return first, second, third, connections, len(accepted)

    first, second, third, before, after = run(talk())
    assert (first.status, first.json()) == (200, {"a": 1})
    assert (second.status, second.json()) == (503, {})
    assert (third.status, third.json()) == (200, {"b": 2})
    assert (before, after) == (1, 2)


def test_a_connection_cut_mid_response_is_an_error():
    async def talk():
        server, port, accepted = await _serve([
            b"HTTP/1.1 200 OK\r\nContent-Length: 10\r\nConnection: close\r\n\r\n{}",
            b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\n{}"])
        http = Connection("127.0.0.1", port)
        try:
            with pytest.raises(HTTPError, match="GET /"):
                await http.request("GET", "/")
            after = await http.request("GET", "/")  # the client opens a new connection
            await http.close()
        finally:
            server.close()
        return after, len(accepted)

    after, connections = run(talk())
    assert (after.status, after.json(), connections) == (200, {}, 2)
