#!/usr/bin/env python3
# Tests of web/serve.py (python3 stdlib only; needs no browser and no site):
#
#   python3 tests/web/test_serve.py [-v]
#
# Starts the server on a free port over a scratch directory and checks Range answers (206,
# byte-exact bodies, Content-Range, 416), HEAD, MIME types, the cross-origin isolation headers,
# 404, 403 for ../ escapes, and the --no-range / --no-isolation test modes. Exit 0 when all pass.
import http.client
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SERVE = os.path.join(HERE, "..", "..", "web", "serve.py")
DATA = bytes((i * 7 + (i >> 8)) & 0xFF for i in range(100_003))  # no period-256 alias


def start(root, *flags):
    p = subprocess.Popen([sys.executable, SERVE, root, "--port", "0", *flags],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    if not line.startswith("serving "):
        p.kill()
        raise RuntimeError("serve.py did not start: %r %s" % (line, p.stderr.read()))
    port = int(line.rstrip().rstrip("/").rsplit(":", 1)[1])
    return p, port


class ServeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="boldcast-serve-test.")
        cls.root = os.path.join(cls.tmp, "site")
        os.makedirs(os.path.join(cls.root, "js"))
        with open(os.path.join(cls.root, "demo.bcv"), "wb") as f:
            f.write(DATA)
        for name, body in [("index.html", b"<!doctype html>hi"), ("js/a.js", b"1"), ("m.wasm", b"\0asm"),
                           ("x.json", b"{}"), ("s.css", b"a{}"), ("g.lut", b"0 0 0"), ("p.png", b"\x89PNG")]:
            with open(os.path.join(cls.root, name), "wb") as f:
                f.write(body)
        with open(os.path.join(cls.tmp, "secret.txt"), "wb") as f:
            f.write(b"outside")
        os.symlink(os.path.join(cls.root, "demo.bcv"), os.path.join(cls.root, "link.bcv"))
        cls.srv, cls.port = start(cls.root)
        cls.servers = [cls.srv]

    @classmethod
    def tearDownClass(cls):
        for p in cls.servers:
            p.send_signal(signal.SIGINT)  # Ctrl-C must exit cleanly
            try:
                rc = p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                rc = "hung"
            if rc != 0:
                raise AssertionError("serve.py did not exit cleanly on SIGINT: %r" % rc)
        shutil.rmtree(cls.tmp)

    def req(self, path, headers=None, method="GET", port=None):
        c = http.client.HTTPConnection("127.0.0.1", port or self.port, timeout=10)
        c.request(method, path, headers=headers or {})
        r = c.getresponse()
        body = r.read()
        c.close()
        return r, body

    def test_whole_file(self):
        r, body = self.req("/demo.bcv")
        self.assertEqual(r.status, 200)
        self.assertEqual(body, DATA)
        self.assertEqual(r.getheader("Content-Length"), str(len(DATA)))
        self.assertEqual(r.getheader("Accept-Ranges"), "bytes")
        self.assertEqual(r.getheader("Content-Type"), "application/octet-stream")
        self.assertEqual(r.getheader("Cache-Control"), "no-cache")

    def test_isolation_headers_everywhere(self):
        for path in ["/", "/index.html", "/demo.bcv", "/missing", "/../secret.txt"]:
            r, _ = self.req(path)
            self.assertEqual(r.getheader("Cross-Origin-Opener-Policy"), "same-origin", path)
            self.assertEqual(r.getheader("Cross-Origin-Embedder-Policy"), "require-corp", path)
            self.assertEqual(r.getheader("Cross-Origin-Resource-Policy"), "same-origin", path)

    def test_ranges(self):
        n = len(DATA)
        cases = [("bytes=0-0", 0, 0), ("bytes=10-4105", 10, 4105), ("bytes=99990-", 99990, n - 1),
                 ("bytes=-64", n - 64, n - 1), ("bytes=5-999999999", 5, n - 1), ("bytes=-999999", 0, n - 1),
                 ("bytes=100-199, 300-399", 100, 199)]  # multi-range: the first range only
        for h, a, b in cases:
            r, body = self.req("/demo.bcv", {"Range": h})
            self.assertEqual(r.status, 206, h)
            self.assertEqual(r.getheader("Content-Range"), "bytes %d-%d/%d" % (a, b, n), h)
            self.assertEqual(r.getheader("Content-Length"), str(b - a + 1), h)
            self.assertEqual(body, DATA[a:b + 1], h)

    def test_unsatisfiable(self):
        for h in ["bytes=%d-" % len(DATA), "bytes=200000-200010", "bytes=-0"]:
            r, _ = self.req("/demo.bcv", {"Range": h})
            self.assertEqual(r.status, 416, h)
            self.assertEqual(r.getheader("Content-Range"), "bytes */%d" % len(DATA), h)

    def test_malformed_range_is_ignored(self):
        for h in ["items=0-5", "bytes=9-3", "bytes=x-y"]:
            r, body = self.req("/demo.bcv", {"Range": h})
            self.assertEqual(r.status, 200, h)
            self.assertEqual(body, DATA, h)

    def test_head(self):
        r, body = self.req("/demo.bcv", method="HEAD")
        self.assertEqual(r.status, 200)
        self.assertEqual(body, b"")
        self.assertEqual(r.getheader("Content-Length"), str(len(DATA)))
        r, body = self.req("/demo.bcv", {"Range": "bytes=0-63"}, method="HEAD")
        self.assertEqual(r.status, 206)
        self.assertEqual(body, b"")
        self.assertEqual(r.getheader("Content-Range"), "bytes 0-63/%d" % len(DATA))

    def test_mime(self):
        want = {"/index.html": "text/html", "/": "text/html", "/js/a.js": "text/javascript",
                "/m.wasm": "application/wasm", "/x.json": "application/json", "/s.css": "text/css",
                "/g.lut": "application/octet-stream", "/p.png": "image/png"}
        for path, t in want.items():
            r, _ = self.req(path)
            self.assertEqual(r.status, 200, path)
            self.assertEqual(r.getheader("Content-Type").split(";")[0], t, path)

    def test_404(self):
        r, body = self.req("/nope.bcv")
        self.assertEqual(r.status, 404)
        self.assertIn(b"404", body)
        self.assertLess(len(body), 200)

    def test_403_outside(self):
        for path in ["/../secret.txt", "/js/../../secret.txt", "/%2e%2e/secret.txt", "/..%2fsecret.txt"]:
            r, body = self.req(path)
            self.assertEqual(r.status, 403, path)
            self.assertNotIn(b"outside", body.replace(b"outside the served", b""), path)

    def test_symlink_inside_is_followed(self):
        r, body = self.req("/link.bcv", {"Range": "bytes=1-8"})
        self.assertEqual(r.status, 206)
        self.assertEqual(body, DATA[1:9])

    def test_post_refused(self):
        r, _ = self.req("/demo.bcv", method="POST")
        self.assertEqual(r.status, 501)

    def test_no_range_mode(self):
        p, port = start(self.root, "--no-range")
        self.servers.append(p)
        r, body = self.req("/demo.bcv", {"Range": "bytes=0-63"}, port=port)
        self.assertEqual(r.status, 200)
        self.assertEqual(body, DATA)
        self.assertIsNone(r.getheader("Content-Range"))
        self.assertIsNone(r.getheader("Accept-Ranges"))

    def test_no_isolation_mode(self):
        p, port = start(self.root, "--no-isolation")
        self.servers.append(p)
        r, _ = self.req("/index.html", port=port)
        self.assertEqual(r.status, 200)
        self.assertIsNone(r.getheader("Cross-Origin-Opener-Policy"))
        self.assertIsNone(r.getheader("Cross-Origin-Embedder-Policy"))
        r, body = self.req("/demo.bcv", {"Range": "bytes=2-3"}, port=port)
        self.assertEqual((r.status, body), (206, DATA[2:4]))

    def test_verbose_and_errors(self):
        r = subprocess.run([sys.executable, SERVE, os.path.join(self.tmp, "nodir"), "--port", "0"],
                           capture_output=True, text=True, timeout=10)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("not a directory", r.stderr)
        r = subprocess.run([sys.executable, SERVE, self.root, "--port", str(self.port)],
                           capture_output=True, text=True, timeout=10)  # port in use
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("cannot listen", r.stderr)


if __name__ == "__main__":
    unittest.main()
