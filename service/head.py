"""``HEAD`` for every ``GET`` (RFC 9110 §9.3.2): the GET's status and headers, no body.

FastAPI's routes answer only the methods they declare, so ``curl -I
/v1/motions/{id}`` fell through to the page mounted at ``/`` and got its 404.
This middleware runs a HEAD request as a GET and drops the body it sends,
keeping the headers (``Content-Length`` included: it is the GET's). One
mechanism for every route, the page's files included; nothing in the
OpenAPI contract changes.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["HeadAsGetMiddleware"]


class HeadAsGetMiddleware:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "HEAD":
            await self.app(scope, receive, send)
            return

        async def send_headers_only(message: Message) -> None:
            if message["type"] == "http.response.body":
                if message.get("more_body", False):
                    return  # the rest of a streamed body: nothing to send
                message = {"type": "http.response.body", "body": b"", "more_body": False}
            await send(message)

        await self.app({**scope, "method": "GET"}, receive, send_headers_only)
