"""deploy/nginx.conf in front of gunicorn workers: TLS, media from the store, gzip, proxy trust.

Debian's nginx runs on free ports with a self-signed certificate made here; the site file is
the repository's own, with only ports, paths and the server name substituted.
"""

from __future__ import annotations

import gzip
import http.client
import re
import ssl
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa

from tests.conftest import ROOT, _csrf_of
from tests.e2e.conftest import LiveServer, free_port, serve_study

NGINX = Path("/usr/sbin/nginx")
pytestmark = pytest.mark.slow


@dataclass
class Proxy:
    """nginx on a TLS port in front of a live server."""

    port: int
    http_port: int
    server: LiveServer

    def request(
        self, method: str, path: str, body: str | None = None, **headers: str
    ) -> tuple[int, http.client.HTTPMessage, bytes]:
        context = ssl.create_default_context()
        context.check_hostname = False
        context.verify_mode = ssl.CERT_NONE
        conn = http.client.HTTPSConnection("127.0.0.1", self.port, context=context, timeout=30)
        try:
            conn.request(method, path, body=body, headers={"Host": "localhost", **headers})
            response = conn.getresponse()
            return response.status, response.headers, response.read()
        finally:
            conn.close()


def render_site(app_port: int, tls_port: int, http_port: int, folder: Path, media: Path) -> str:
    """Return deploy/nginx.conf with this test's ports, certificate and media root."""
    site = (ROOT / "deploy" / "nginx.conf").read_text()
    replacements = {
        "server 127.0.0.1:8000;": f"server 127.0.0.1:{app_port};",
        "listen 443 ssl http2;": f"listen 127.0.0.1:{tls_port} ssl http2;",
        "listen [::]:443 ssl http2;": "",
        "listen 80;": f"listen 127.0.0.1:{http_port};",
        "listen [::]:80;": "",
        "/etc/ssl/avlab/fullchain.pem": str(folder / "cert.pem"),
        "/etc/ssl/avlab/privkey.pem": str(folder / "key.pem"),
        "root /srv/avlab/instance/media;": f"root {media};",
        "server_name avlab.example.org;": "server_name localhost;",
    }
    for old, new in replacements.items():
        assert old in site, f"deploy/nginx.conf no longer has {old!r}"
        site = site.replace(old, new)
    return site


@pytest.fixture
def proxy(sqlite_template: dict[str, Any], tmp_path: Path, tutor_dir: Path) -> Iterator[Proxy]:
    assert NGINX.exists(), "nginx is missing: scripts/test-services.sh installs it"
    run = serve_study(
        sqlite_template,
        tmp_path,
        tutor_dir / "experiment.yaml",
        2,
        args=("--workers", "2"),
        env={"AVLAB_TRUSTED_PROXIES": "127.0.0.1", "AVLAB_SECURE_COOKIES": "1"},
    )
    server = next(run)
    folder = tmp_path / "nginx"
    folder.mkdir()
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "1",
            "-subj",
            "/CN=localhost",
            "-keyout",
            str(folder / "key.pem"),
            "-out",
            str(folder / "cert.pem"),
        ],
        check=True,
        capture_output=True,
    )
    app_port = int(server.url.rsplit(":", 1)[1])
    tls_port, http_port = free_port(), free_port()
    (folder / "site.conf").write_text(
        render_site(app_port, tls_port, http_port, folder, server.media_folder)
    )
    temp = {name: folder / name for name in ("body", "proxy", "fastcgi", "uwsgi", "scgi")}
    (folder / "nginx.conf").write_text(
        f"""user root;
worker_processes 1;
pid {folder / "nginx.pid"};
error_log {folder / "error.log"} warn;
events {{ worker_connections 1024; }}
http {{
    access_log {folder / "access.log"};
    client_body_temp_path {temp["body"]};
    proxy_temp_path {temp["proxy"]};
    fastcgi_temp_path {temp["fastcgi"]};
    uwsgi_temp_path {temp["uwsgi"]};
    scgi_temp_path {temp["scgi"]};
    include {folder / "site.conf"};
}}
"""
    )
    check = subprocess.run(
        [str(NGINX), "-t", "-c", str(folder / "nginx.conf"), "-p", str(folder)],
        capture_output=True,
        text=True,
    )
    assert check.returncode == 0, check.stderr
    nginx = subprocess.Popen(
        [str(NGINX), "-c", str(folder / "nginx.conf"), "-p", str(folder), "-g", "daemon off;"]
    )
    proxy = Proxy(tls_port, http_port, server)
    deadline = time.monotonic() + 20
    while True:
        try:
            if proxy.request("GET", "/healthz")[0] == 200:
                break
        except OSError:
            if nginx.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError((folder / "error.log").read_text()) from None
            time.sleep(0.2)
    try:
        yield proxy
    finally:
        nginx.terminate()
        nginx.wait(timeout=10)
        run.close()


def _media(proxy: Proxy) -> tuple[str, bytes, str]:
    from app.extensions import db
    from app.models import MediaFile

    app = proxy.server.app()
    with app.app_context():
        rows = db.session.scalars(sa.select(MediaFile).order_by(MediaFile.size.desc())).all()
        video = next(r for r in rows if r.extension in ("webm", "mp4"))
        name, sha = video.filename, video.sha256
        db.session.remove()
        db.engine.dispose()
    data = (proxy.server.media_folder / sha[:2] / name).read_bytes()
    return name, data, video.mime_type


def test_participant_page_through_tls_proxy(proxy: Proxy):
    token = proxy.server.tokens[0]
    status, headers, body = proxy.request("GET", f"/p/{token}")
    assert status == 200 and b"csrf_token" in body
    assert "script-src 'self'" in headers["Content-Security-Policy"]
    assert headers["Strict-Transport-Security"].startswith("max-age=")
    assert "Secure" in headers["Set-Cookie"] and "HttpOnly" in headers["Set-Cookie"]
    csrf = _csrf_of(body.decode())
    cookie = headers["Set-Cookie"].split(";", 1)[0]
    form = {"Content-Type": "application/x-www-form-urlencoded", "Cookie": cookie}
    # The app sees HTTPS through the trusted proxy, so Flask-WTF's strict referrer check
    # applies: a POST without a same-site Referer is refused, one with it goes through.
    assert proxy.request("POST", f"/p/{token}/consent", f"csrf_token={csrf}", **form)[0] == 403
    referer = f"https://localhost:{proxy.port}/p/{token}"  # the host as the proxy forwards it
    done = proxy.request(
        "POST", f"/p/{token}/consent", f"csrf_token={csrf}", **form, Referer=referer
    )
    assert done[0] == 303, re.findall(rb"<p>(.*?)</p>", done[2])
    # A Referer that is not a URL is a 400, not an error in the CSRF check.
    bad = {**form, "Referer": f"https://localhost:{proxy.port}:1/"}
    assert proxy.request("POST", f"/p/{token}/consent", f"csrf_token={csrf}", **bad)[0] == 400
    # Plain HTTP is sent to HTTPS.
    conn = http.client.HTTPConnection("127.0.0.1", proxy.http_port, timeout=10)
    conn.request("GET", f"/p/{token}", headers={"Host": "localhost"})
    redirect = conn.getresponse()
    assert redirect.status == 301 and redirect.headers["Location"].startswith("https://")
    conn.close()


def test_media_range_requests_are_served_by_nginx_from_the_store(proxy: Proxy):
    name, data, mime = _media(proxy)
    status, headers, body = proxy.request("GET", f"/media/{name}", Range="bytes=100-1099")
    assert status == 206
    assert headers["Content-Range"] == f"bytes 100-1099/{len(data)}"
    assert body == data[100:1100]
    assert headers["Content-Type"] == mime
    assert (
        "immutable" in headers["Cache-Control"] and "max-age=31536000" in headers["Cache-Control"]
    )
    assert headers["X-Content-Type-Options"] == "nosniff"
    # nginx answered, not Python: gunicorn's access log has no line for it.
    assert name not in proxy.server.log.read_text()
    assert proxy.request("GET", "/media/" + "0" * 64 + ".webm")[0] == 404
    assert proxy.request("GET", "/media/../../etc/passwd")[0] in (400, 404)


def test_json_is_gzipped(proxy: Proxy):
    status, headers, body = proxy.request("GET", "/api/openapi.json", **{"Accept-Encoding": "gzip"})
    assert status == 200 and headers["Content-Encoding"] == "gzip"
    assert re.search(rb'"openapi"', gzip.decompress(body))
