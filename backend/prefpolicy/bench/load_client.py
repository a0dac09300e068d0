"""The benchmark's own HTTP clients: many at once on one event loop, each on one
keep-alive connection, at a fraction of a millisecond of CPU per request.

The load of ``prefpolicy bench`` runs on the server's machine, so what its
clients spend on a request is taken from the server.  httpx clients in threads
spent about 14 ms of CPU on each answer under 20 at once (a third of the two
cores); these spend a few hundred microseconds.  They speak just the HTTP/1.1
the bench needs: a request with a JSON body, a response with a Content-Length
or chunked body, the connection kept open unless the server closes it.
"""

from __future__ import annotations

import asyncio

import orjson


class HTTPError(Exception):
    """The server broke the connection or answered what is not HTTP/1.1."""


class Response:
    __slots__ = ("status", "body")

    def __init__(self, status: int, body: bytes):
        self.status, self.body = status, body

    def json(self):
        return orjson.loads(self.body)


class Connection:
    """One client's connection to ``host:port``, opened on first use and after a close."""

    def __init__(self, host: str, port: int, headers: dict[str, str] | None = None):
        self.host, self.port = host, port
        fixed = {"Host": f"{host}:{port}", **(headers or {})}
        self._head = "".join(f"{k}: {v}\r\n" for k, v in fixed.items()).encode("latin-1")
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None

    async def request(self, method: str, path: str, json=None) -> Response:
        if self._writer is None:
            self._reader, self._writer = await asyncio.open_connection(self.host, self.port)
        body = b"" if json is None else orjson.dumps(json)
        head = f"{method} {path} HTTP/1.1\r\n".encode("latin-1") + self._head
        if json is not None:
            head += b"Content-Type: application/json\r\n"
        self._writer.write(head + b"Content-Length: %d\r\n\r\n" % len(body) + body)
        try:
            return await self._response()
        except (asyncio.IncompleteReadError, ConnectionError, ValueError) as exc:
            await self.close()
            raise HTTPError(f"{method} {path}: {exc!r}") from exc

    async def _response(self) -> Response:
        reader = self._reader
        lines = (await reader.readuntil(b"\r\n\r\n")).decode("latin-1").split("\r\n")
        version, status = lines[0].split(" ", 2)[:2]
        if not version.startswith("HTTP/1."):
            raise ValueError(f"not an HTTP/1.1 response: {lines[0]!r}")
        headers = {}
        for line in lines[1:]:
            name, sep, value = line.partition(":")
            if sep:
                headers[name.strip().lower()] = value.strip()
        if headers.get("transfer-encoding", "").lower() == "chunked":
            chunks = []
            while size := int((await reader.readuntil(b"\r\n")).split(b";")[0], 16):
                chunks.append(await reader.readexactly(size + 2))
            await reader.readuntil(b"\r\n")  # no trailers are sent
            body = b"".join(chunk[:-2] for chunk in chunks)
        else:
            body = await reader.readexactly(int(headers.get("content-length", 0)))
        if headers.get("connection", "").lower() == "close":
            await self.close()
        return Response(int(status), body)

    async def close(self) -> None:
        writer, self._reader, self._writer = self._writer, None, None
        if writer is not None:
            writer.close()
            try:
                await writer.wait_closed()
            except (ConnectionError, OSError):
                pass
