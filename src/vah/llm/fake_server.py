"""A scriptable OpenAI-compatible chat-completions server for tests (stdlib only).

It listens on 127.0.0.1 on a free port, speaks ``POST /v1/chat/completions``
and ``GET /v1/models``, and records every request body, so a test can check
exactly what a component sent. Each request takes the next `Reply` from a
queue, or asks a function of the request body::

    srv = FakeChatServer([Reply.json({"roles": []}), Reply.error(500), Reply.slow(2.0)])
    with srv as base_url:
        ...  # LLMConfig(base_url=base_url, ...)
    srv.requests  # every body received, in order

Replies cover what real servers do wrong: HTTP errors, slow answers (client
timeouts), empty content, ``finish_reason='length'``, prose or fences around
JSON, reasoning in ``reasoning`` or ``reasoning_content``. Error replies carry
``retry-after-ms`` (default 5 ms) so the client's retries stay fast in tests.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass(frozen=True)
class Reply:
    """One scripted HTTP answer."""

    status: int = 200
    content: str | None = ""
    reasoning: str | None = None
    reasoning_field: str = "reasoning_content"  # vLLM; Ollama and newer vLLM use "reasoning"
    finish_reason: str = "stop"
    delay: float = 0.0  # seconds before answering (longer than the client timeout = a timeout)
    raw: str | None = None  # a verbatim body instead of a chat completion
    headers: dict[str, str] = field(default_factory=dict)
    usage: tuple[int, int] | None = None  # (prompt, completion) tokens; None = estimated

    @classmethod
    def ok(cls, content: str, **kw: Any) -> Reply:
        """A normal answer with this content."""
        return cls(content=content, **kw)

    @classmethod
    def json(cls, value: Any, **kw: Any) -> Reply:
        """A normal answer whose content is ``value`` as JSON."""
        return cls(content=json.dumps(value), **kw)

    @classmethod
    def error(
        cls,
        status: int = 500,
        message: str = "internal server error",
        retry_after_ms: int | None = 5,
        **kw: Any,
    ) -> Reply:
        """An HTTP error in the OpenAI error shape."""
        headers = {"retry-after-ms": str(retry_after_ms)} if retry_after_ms is not None else {}
        body = json.dumps({"error": {"message": message, "type": "server_error", "code": status}})
        return cls(status=status, raw=body, headers=headers, **kw)

    @classmethod
    def slow(cls, delay: float, then: Reply | None = None) -> Reply:
        """``then`` (default: an empty JSON object) after ``delay`` seconds."""
        return replace(then or cls(content="{}"), delay=delay)

    @classmethod
    def empty(cls, **kw: Any) -> Reply:
        """No content at all (``content: null``), as when everything went into the reasoning."""
        return cls(content=None, **kw)

    @classmethod
    def length(cls, content: str = '{"roles": [', **kw: Any) -> Reply:
        """An answer cut off at the token limit."""
        return cls(content=content, finish_reason="length", **kw)


Scripted = Reply | str | dict | list
ScriptFn = Callable[[dict[str, Any]], Scripted]


def _as_reply(item: Scripted) -> Reply:
    if isinstance(item, Reply):
        return item
    if isinstance(item, str):
        return Reply.ok(item)
    return Reply.json(item)


class _Handler(BaseHTTPRequestHandler):
    server: _Server

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002  # keep test output quiet
        pass

    def _send(self, status: int, body: str, headers: dict[str, str] | None = None) -> None:
        data = body.encode("utf-8")
        try:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            for k, v in (headers or {}).items():
                self.send_header(k, v)
            self.end_headers()
            self.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):  # the client timed out and left
            pass

    def do_GET(self) -> None:
        fake = self.server.fake
        if self.path.rstrip("/") == "/v1/models":
            self._send(
                200,
                json.dumps(
                    {
                        "object": "list",
                        "data": [
                            {
                                "id": fake.model,
                                "object": "model",
                                "created": 0,
                                "owned_by": "vah-fake",
                            }
                        ],
                    }
                ),
            )
        else:
            self._send(404, json.dumps({"error": {"message": f"no route {self.path}"}}))

    def do_POST(self) -> None:
        fake = self.server.fake
        length = int(self.headers.get("Content-Length") or 0)
        raw = self.rfile.read(length).decode("utf-8", "replace")
        if self.path.rstrip("/") != "/v1/chat/completions":
            self._send(404, json.dumps({"error": {"message": f"no route {self.path}"}}))
            return
        try:
            body = json.loads(raw)
        except json.JSONDecodeError:
            self._send(400, json.dumps({"error": {"message": "request body is not JSON"}}))
            return
        reply, n = fake._next(body, dict(self.headers.items()))
        if reply.delay > 0 and fake._stopping.wait(reply.delay):
            return  # server stopping: drop the connection
        if reply.raw is not None:
            self._send(reply.status, reply.raw, reply.headers)
            return
        self._send(reply.status, json.dumps(fake._completion(body, reply, n)), reply.headers)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    block_on_close = False
    allow_reuse_address = True
    fake: FakeChatServer


class FakeChatServer:
    """The server: a queue of replies or a function of the request body, plus the request log."""

    def __init__(
        self,
        script: Iterable[Scripted] | ScriptFn | None = None,
        *,
        model: str = "fake-model",
        default: Scripted | ScriptFn | None = None,
    ) -> None:
        self.model = model
        self._fn: ScriptFn | None = script if callable(script) else None
        self._queue: list[Scripted] = [] if (script is None or callable(script)) else list(script)
        self._default = default
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self.requests: list[dict[str, Any]] = []  # every chat-completions body, in arrival order
        self.headers: list[dict[str, str]] = []  # their HTTP headers (lower-case names)
        self._httpd: _Server | None = None
        self._thread: threading.Thread | None = None

    # -- scripting -------------------------------------------------------------
    def push(self, *items: Scripted) -> None:
        """Queue more replies."""
        with self._lock:
            self._queue.extend(items)

    def _next(self, body: dict[str, Any], headers: dict[str, str]) -> tuple[Reply, int]:
        with self._lock:
            self.requests.append(body)
            self.headers.append({k.lower(): v for k, v in headers.items()})
            n = len(self.requests)
            if self._fn is None and self._queue:
                return _as_reply(self._queue.pop(0)), n
            source = self._fn or self._default
        if source is None:
            return Reply.error(
                599,
                "fake server: script exhausted",
                retry_after_ms=None,
                headers={"x-should-retry": "false"},
            ), n
        return _as_reply(source(body) if callable(source) else source), n

    def _completion(self, body: dict[str, Any], reply: Reply, n: int) -> dict[str, Any]:
        message: dict[str, Any] = {"role": "assistant", "content": reply.content}
        if reply.reasoning is not None:
            message[reply.reasoning_field] = reply.reasoning
        if reply.usage is not None:
            prompt, completion = reply.usage
        else:  # a deterministic estimate, about four characters a token
            prompt = len(json.dumps(body.get("messages", []))) // 4 + 1
            completion = len(reply.content or "") // 4 + len(reply.reasoning or "") // 4 + 1
        return {
            "id": f"chatcmpl-fake-{n}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": body.get("model") or self.model,
            "choices": [
                {
                    "index": 0,
                    "message": message,
                    "finish_reason": reply.finish_reason,
                    "logprobs": None,
                }
            ],
            "usage": {
                "prompt_tokens": prompt,
                "completion_tokens": completion,
                "total_tokens": prompt + completion,
            },
        }

    # -- inspection ------------------------------------------------------------
    def messages(self) -> list[list[dict[str, Any]]]:
        """The ``messages`` of every request received."""
        with self._lock:
            return [list(b.get("messages", [])) for b in self.requests]

    # -- lifecycle -------------------------------------------------------------
    @property
    def base_url(self) -> str:
        if self._httpd is None:
            raise RuntimeError("the fake server is not running")
        host, port = self._httpd.server_address[:2]
        return f"http://{host.decode() if isinstance(host, bytes) else host}:{port}/v1"

    def start(self) -> str:
        """Start serving on a free port of 127.0.0.1; returns the base URL."""
        self._stopping.clear()
        self._httpd = _Server(("127.0.0.1", 0), _Handler)
        self._httpd.fake = self
        self._thread = threading.Thread(
            target=self._httpd.serve_forever,
            kwargs={"poll_interval": 0.05},
            name="vah-fake-llm",
            daemon=True,
        )
        self._thread.start()
        return self.base_url

    def stop(self) -> None:
        """Stop serving; slow replies still sleeping are abandoned."""
        self._stopping.set()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> str:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
