"""The bench's lean HTTP clients read what httpx reads, keep their connection, and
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


def test_a_lean_client_reads_the_server_as_httpx_does(tmp_path):
    server = Server(f"sqlite:///{tmp_path / 'lean.sqlite'}", tmp_path)
    try:
        async def session():
            http = Connection("127.0.0.1", server.port, {"Authorization": f"Bearer {server.token}"})
            created = await http.request("POST", "/api/sessions",
                                         {"name": "lean", "seed": 3, "settings": FAST})
            writer = http._writer
            sid = created.json()["id"]
            query = await http.request("GET", f"/api/sessions/{sid}/query")
            missing = await http.request("GET", "/api/sessions/nosuch/query")
            assert http._writer is writer  # one connection for all three
            await http.close()
            return created, sid, query, missing

        created, sid, query, missing = run(session())
        assert created.status == 201 and query.status == 200 and missing.status == 404
        with server.client() as http:
            assert query.json() == http.get(f"/api/sessions/{sid}/query").json()
            assert missing.json() == http.get("/api/sessions/nosuch/query").json()
    finally:
        server.stop()


async def _serve_once(replies: list[bytes]):
    """A loopback server that answers each request of one connection with the next reply."""
    async def handle(reader, writer):
        for reply in replies:
            await reader.readuntil(b"\r\n\r\n")
            writer.write(reply)
            await writer.drain()
        writer.close()

    server = await asyncio.start_server(handle, "127.0.0.1", 0)
    return server, server.sockets[0].getsockname()[1]


def test_chunked_bodies_and_closed_connections():
    async def talk():
        server, port = await _serve_once([
            b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n"
            b"4\r\n{\"a\"\r\n3;ext=1\r\n: 1\r\n1\r\n}\r\n0\r\n\r\n",
            b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 2\r\nConnection: close\r\n"
            b"\r\n{}"])
        http = Connection("127.0.0.1", port)
        first = await http.request("GET", "/")
        second = await http.request("POST", "/", {"x": 1})
        assert http._writer is None  # closed, as the server said
        server.close()
        return first, second

    first, second = run(talk())
    assert (first.status, first.json()) == (200, {"a": 1})
    assert (second.status, second.json()) == (503, {})


def test_a_connection_cut_mid_response_is_an_error():
    async def talk():
        server, port = await _serve_once([b"HTTP/1.1 200 OK\r\nContent-Length: 10\r\n\r\n{}"])
        http = Connection("127.0.0.1", port)
        try:
            with pytest.raises(HTTPError, match="GET /"):
                await http.request("GET", "/")
        finally:
            server.close()

    run(talk())
