"""A loopback stand-in for the Hugging Face Hub, enough for ``snapshot_download`` of a dataset.

It serves the routes ``huggingface_hub`` 2.7.0 calls (its pinned version; checked against the
request log): the revision lookup, the recursive tree listing, and ``HEAD``/``GET`` of each file
with the ``X-Repo-Commit``, ``ETag`` and ``Content-Length`` headers it requires. Files live in
memory as ``{repo path: bytes}``; no network beyond 127.0.0.1 is touched.
"""

from __future__ import annotations

import hashlib
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from urllib.parse import unquote, urlsplit

COMMIT = "0123456789abcdef0123456789abcdef01234567"


class FakeHub:
    """Serve ``files`` as dataset ``repo_id`` at commit ``COMMIT`` (branch ``main``) on 127.0.0.1.

    Use as a context manager; ``url`` is the endpoint, ``requests`` logs ``(method, path)``.
    """

    def __init__(self, repo_id: str, files: dict[str, bytes]) -> None:
        self.repo_id = repo_id
        self.files = files
        self.requests: list[tuple[str, str]] = []
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), _handler(self))
        self._server.daemon_threads = True
        self._thread = threading.Thread(
            target=self._server.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True
        )

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host!s}:{port}"

    def __enter__(self) -> FakeHub:
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()

    def stop(self) -> None:
        """Shut the server down and release its port; later connections are refused."""
        if self._thread.is_alive():
            self._server.shutdown()
        self._server.server_close()

    def respond(self, method: str, path: str) -> tuple[int, dict[str, str], bytes]:
        """Status, headers and body for a request (the body is dropped for ``HEAD``)."""
        self.requests.append((method, path))
        api = f"/api/datasets/{self.repo_id}/"
        resolve = f"/datasets/{self.repo_id}/resolve/"
        if method == "GET" and path.startswith(api + "revision/"):
            revision = path.removeprefix(api + "revision/")
            if revision not in ("main", COMMIT):
                return _error(404, "RevisionNotFound", f"Invalid rev id: {revision}")
            return _json({"id": self.repo_id, "sha": COMMIT, "private": False})
        if method == "GET" and path == api + f"tree/{COMMIT}":
            listing = [
                {"type": "file", "path": name, "size": len(data), "oid": _oid(data)}
                for name, data in sorted(self.files.items())
            ]
            return _json(listing)
        if method in ("GET", "HEAD") and path.startswith(resolve):
            revision, _, name = path.removeprefix(resolve).partition("/")
            if revision not in ("main", COMMIT):
                return _error(404, "RevisionNotFound", f"Invalid rev id: {revision}")
            if name not in self.files:
                return _error(404, "EntryNotFound", f"{name} does not exist")
            data = self.files[name]
            headers = {"X-Repo-Commit": COMMIT, "ETag": f'"{_oid(data)}"'}
            return 200, headers, data
        return _error(404, "RepoNotFound", "Repository not found")


def _handler(hub: FakeHub) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.0"  # one request per connection: stop() really goes offline

        def do_GET(self) -> None:
            self._answer("GET")

        def do_HEAD(self) -> None:
            self._answer("HEAD")

        def _answer(self, method: str) -> None:
            status, headers, body = hub.respond(method, unquote(urlsplit(self.path).path))
            self.send_response(status)
            for name, value in headers.items():
                self.send_header(name, value)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            if method == "GET":
                self.wfile.write(body)

        def log_message(self, format: str, *args: object) -> None:
            """Keep the test output quiet; ``hub.requests`` records every request."""

    return Handler


def _oid(data: bytes) -> str:
    return hashlib.sha1(data).hexdigest()  # a git-style object id


def _json(value: object) -> tuple[int, dict[str, str], bytes]:
    return 200, {"Content-Type": "application/json"}, json.dumps(value).encode()


def _error(status: int, code: str, message: str) -> tuple[int, dict[str, str], bytes]:
    headers = {"Content-Type": "application/json", "X-Error-Code": code}
    return status, headers, json.dumps({"error": message}).encode()
