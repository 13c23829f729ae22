#!/usr/bin/env python3
# A static file server for the web player (build-web/site/), python3 stdlib only.
#
#   python3 web/serve.py DIR [--port PORT] [--host HOST] [--verbose] [--no-range] [--no-isolation]
#
#   --port PORT     default 8080; 0 picks a free port (the chosen one is in the printed line)
#   --host HOST     default 127.0.0.1
#   --verbose       log every request to stderr (quiet otherwise)
#   --no-range      ignore Range headers and always answer 200 with the whole file, as a server
#                   without Range support does (for the page's "needs Range" error test)
#   --no-isolation  omit Cross-Origin-Opener-Policy / -Embedder-Policy, so the page is not
#                   cross-origin isolated (no SharedArrayBuffer: the single-threaded module)
#
# Prints one line "serving DIR at http://HOST:PORT/" (flushed) once it accepts connections.
# Every response carries COOP same-origin, COEP require-corp and CORP same-origin (the page is
# then cross-origin isolated and the pthreads build can run), Cache-Control: no-cache and,
# for files, Accept-Ranges: bytes. Range: bytes=a-b, bytes=a- and bytes=-n give 206 with
# Content-Range; a range that starts at or past the end (or bytes=-0) gives 416 with
# Content-Range: bytes */SIZE. A multi-range request (a-b,c-d) is answered with its first range
# only (206, no multipart body): the page never asks for more than one. A malformed Range
# header is ignored (200, whole file), as RFC 9110 allows. Paths that resolve outside DIR
# (../, %2e%2e/) get 403 (symlinks inside DIR are followed); missing files 404 with a short
# text body; a directory serves its index.html. GET and HEAD only (others: 501). Ctrl-C exits with status 0.
import argparse
import email.utils
import os
import re
import shutil
import sys
import urllib.parse
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

MIME = {
    ".html": "text/html; charset=utf-8",
    ".htm": "text/html; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".wasm": "application/wasm",
    ".json": "application/json",
    ".map": "application/json",
    ".bcv": "application/octet-stream",
    ".lut": "application/octet-stream",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".svg": "image/svg+xml",
    ".ico": "image/x-icon",
    ".txt": "text/plain; charset=utf-8",
    ".md": "text/plain; charset=utf-8",
    ".gz": "application/gzip",
    ".nii": "application/octet-stream",
}
RANGE_RE = re.compile(r"^\s*bytes\s*=\s*(\d*)\s*-\s*(\d*)\s*$")
CHUNK = 1 << 20


def parse_range(header, size):
    """(start, end_inclusive), "unsatisfiable", or None (no usable Range: serve the whole file)."""
    if not header:
        return None
    first = header.split(",")[0]  # multi-range: the first range only (documented above)
    m = RANGE_RE.match(first)
    if not m or (m.group(1) == "" and m.group(2) == ""):
        return None
    a, b = m.group(1), m.group(2)
    if a == "":  # suffix: the last n bytes
        n = int(b)
        if n == 0 or size == 0:
            return "unsatisfiable"
        return (max(0, size - n), size - 1)
    start = int(a)
    end = size - 1 if b == "" else int(b)
    if b != "" and end < start:
        return None  # invalid syntax per RFC 9110: ignore the header
    if start >= size:
        return "unsatisfiable"
    return (start, min(end, size - 1))


class Handler(BaseHTTPRequestHandler):
    server_version = "boldcast-serve/1"
    protocol_version = "HTTP/1.1"  # keep-alive: the page fetches many ranges

    def log_message(self, fmt, *args):
        if self.server.verbose:
            sys.stderr.write("%s - %s\n" % (self.address_string(), fmt % args))

    def common_headers(self):
        if not self.server.no_isolation:
            self.send_header("Cross-Origin-Opener-Policy", "same-origin")
            self.send_header("Cross-Origin-Embedder-Policy", "require-corp")
        self.send_header("Cross-Origin-Resource-Policy", "same-origin")
        self.send_header("Cache-Control", "no-cache")

    def small(self, status, text, extra=()):
        body = (text + "\n").encode()
        self.send_response(status)
        self.common_headers()
        for k, v in extra:
            self.send_header(k, v)
        self.send_header("Content-Type", "text/plain; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def resolve(self):
        """The file's real path, or an HTTP status to answer with."""
        path = urllib.parse.unquote(urllib.parse.urlsplit(self.path).path)
        if "\x00" in path:
            return HTTPStatus.BAD_REQUEST
        root = self.server.root
        # Lexical check (no symlink resolution): a symlink inside DIR is followed, so a site may
        # link its demo.bcv to the build's run.bcv; "../" and absolute escapes are refused.
        full = os.path.normpath(os.path.join(root, path.lstrip("/")))
        if full != root and not full.startswith(root + os.sep):
            return HTTPStatus.FORBIDDEN
        if os.path.isdir(full):
            full = os.path.join(full, "index.html")
        if not os.path.isfile(full):
            return HTTPStatus.NOT_FOUND
        return full

    def do_HEAD(self):
        self.do_GET()

    def do_GET(self):
        full = self.resolve()
        if full == HTTPStatus.FORBIDDEN:
            return self.small(403, "403 forbidden: outside the served directory")
        if full == HTTPStatus.NOT_FOUND:
            return self.small(404, "404 not found: " + urllib.parse.urlsplit(self.path).path)
        if isinstance(full, HTTPStatus):
            return self.small(int(full), "%d %s" % (full, full.phrase))
        try:
            f = open(full, "rb")
        except OSError as e:
            return self.small(403, "403 forbidden: " + e.strerror)
        with f:
            st = os.fstat(f.fileno())
            size = st.st_size
            ctype = MIME.get(os.path.splitext(full)[1].lower(), "application/octet-stream")
            rng = None if self.server.no_range else parse_range(self.headers.get("Range"), size)
            if rng == "unsatisfiable":
                return self.small(416, "416 range not satisfiable", [("Content-Range", "bytes */%d" % size)])
            if rng is None:
                start, end, status = 0, size - 1, 200
            else:
                (start, end), status = rng, 206
            length = end - start + 1 if size else 0
            self.send_response(status)
            self.common_headers()
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(length))
            self.send_header("Last-Modified", email.utils.formatdate(st.st_mtime, usegmt=True))
            if not self.server.no_range:
                self.send_header("Accept-Ranges", "bytes")
            if status == 206:
                self.send_header("Content-Range", "bytes %d-%d/%d" % (start, end, size))
            self.end_headers()
            if self.command == "HEAD" or length == 0:
                return
            f.seek(start)
            left = length
            try:
                while left > 0:
                    buf = f.read(min(CHUNK, left))
                    if not buf:
                        break
                    self.wfile.write(buf)
                    left -= len(buf)
            except (BrokenPipeError, ConnectionResetError):
                pass  # the page aborted a fetch it no longer needs

    def not_allowed(self):
        self.small(501, "501 only GET and HEAD")

    do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = not_allowed


class Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True


def main():
    ap = argparse.ArgumentParser(description="Serve a directory for the boldcast web player.")
    ap.add_argument("dir")
    ap.add_argument("--port", type=int, default=8080)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--no-range", action="store_true")
    ap.add_argument("--no-isolation", action="store_true")
    a = ap.parse_args()
    if not os.path.isdir(a.dir):
        print("error: %s is not a directory" % a.dir, file=sys.stderr)
        return 1
    try:
        srv = Server((a.host, a.port), Handler)
    except OSError as e:
        print("error: cannot listen on %s:%d: %s" % (a.host, a.port, e.strerror), file=sys.stderr)
        return 1
    srv.root = os.path.abspath(a.dir)
    srv.verbose, srv.no_range, srv.no_isolation = a.verbose, a.no_range, a.no_isolation
    host, port = srv.server_address[:2]
    print("serving %s at http://%s:%d/" % (a.dir, host, port), flush=True)
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
