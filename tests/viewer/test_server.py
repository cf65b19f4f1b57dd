"""The server answers only for the page and the files named on the command line, on
127.0.0.1 only; the served page works like the --html one."""

from __future__ import annotations

import http.client
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from animtool.viewer import ViewerServer, open_file

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def server(asset_path) -> Iterator[ViewerServer]:
    srv = ViewerServer([open_file(asset_path("humanoid.glb"))])
    srv.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()


def _get(srv: ViewerServer, path: str, host: str | None = None) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=10)
    try:
        # putrequest sends the path exactly as given: no normalisation, no re-encoding
        conn.putrequest("GET", path, skip_host=True)
        conn.putheader("Host", host or f"127.0.0.1:{srv.port}")
        conn.endheaders()
        response = conn.getresponse()
        return response.status, response.read()
    finally:
        conn.close()


def test_serves_the_page_and_the_named_file(server: ViewerServer, asset_path) -> None:
    status, body = _get(server, "/")
    assert status == 200 and b"animtool-data" in body
    status, body = _get(server, "/files/0")
    assert status == 200
    assert body == asset_path("humanoid.glb").read_bytes()


SECRET_NAMES = ["README.md", "pyproject.toml", "sample_assets/humanoid.gltf",
                "sample_assets/humanoid.bin"]


@pytest.mark.parametrize("path", [
    "/../README.md", "/files/../README.md", "/files/0/../../README.md", "/files/../../etc/passwd",
    "/%2e%2e/README.md", "/%2E%2E%2FREADME.md", "/files/%2e%2e/%2e%2e/etc/passwd",
    "/files%2f0", "/files/%30", "/files/1", "/files/-1", "/files/0/", "/files/0/x",
    "/etc/passwd", "//etc/passwd", "/%2Fetc%2Fpasswd", "/..%2F..%2F..%2Fetc%2Fpasswd",
    "/static/three/build/three.module.js", "/viewer.js", "/sample_assets/humanoid.bin",
    "http://127.0.0.1/../README.md", "/\\..\\README.md", "/favicon.ico",
])
def test_everything_else_is_404(server: ViewerServer, path: str) -> None:
    status, body = _get(server, path)
    assert status == 404, path
    for name in SECRET_NAMES:
        assert (REPO / name).read_bytes()[:64] not in body


def test_absolute_paths_of_real_files_are_404(server: ViewerServer, asset_path) -> None:
    for target in (asset_path("humanoid.glb"), REPO / "README.md", Path("/etc/passwd")):
        for form in (str(target), "/" + str(target), str(target).replace("/", "%2F")):
            assert _get(server, form)[0] == 404, form


def test_foreign_host_header_refused(server: ViewerServer) -> None:
    assert _get(server, "/", host="evil.example:80")[0] == 403
    assert _get(server, "/files/0", host=f"attacker.test:{server.port}")[0] == 403
    assert _get(server, "/", host=f"localhost:{server.port}")[0] == 200


def _other_addresses() -> list[str]:
    """This machine's non-loopback IPv4 addresses (may be none in a sandbox)."""
    found = set()
    try:
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.add(info[4][0])
    except OSError:
        pass
    try:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.connect(("192.0.2.1", 9))  # no packet is sent for UDP connect
        found.add(probe.getsockname()[0])
        probe.close()
    except OSError:
        pass
    return sorted(a for a in found if not a.startswith("127."))


def _listening_addresses(port: int) -> list[str]:
    """Local addresses in LISTEN state on ``port`` from /proc/net/tcp{,6} (hex, as the kernel
    writes them)."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:
                out.append(addr)
    return out


def test_listens_on_loopback_only(server: ViewerServer) -> None:
    assert server.server_address[0] == "127.0.0.1"
    if Path("/proc/net/tcp").exists():
        assert _listening_addresses(server.port) == ["0100007F"]  # 127.0.0.1, nothing else
    for address in _other_addresses():
        with pytest.raises(OSError):
            socket.create_connection((address, server.port), timeout=2).close()


def test_cli_serves_on_a_free_loopback_port_and_stops_on_ctrl_c(asset_path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "animtool.cli.main", "view",
                             str(asset_path("humanoid.glb")), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/")
        port = int(url.rsplit(":", 1)[1].rstrip("/"))
        assert port > 0
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/files/0")
        assert conn.getresponse().read() == asset_path("humanoid.glb").read_bytes()
        conn.close()
        if Path("/proc/net/tcp").exists():
            assert _listening_addresses(port) == ["0100007F"]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_served_page_works(server: ViewerServer, asset_path, open_page) -> None:
    import numpy as np

    from animtool.io.anyformat import load_any

    page = open_page(server.url)
    asset = load_any(asset_path("humanoid.glb"))
    assert page.js("window.animtool.clips") == [c.name for c in asset.clips]
    clip = asset.clips[1]
    pose = clip.sample(asset.scene, [0.37])
    world = asset.scene.world_matrices(pose.translation, pose.rotation, pose.scale)[0, :, :3, 3]
    got = page.js("([c, t]) => window.animtool.pose(c, t)", [clip.name, 0.37])
    theirs = np.array([got[str(int(n))] for n in asset.scene.nodes])
    from animtool.passes.compress import rig_height

    assert np.abs(theirs - world).max() < 1e-5 * rig_height(asset)
    assert page.errors == []
    requested = {u.split(str(server.port), 1)[1] for u in page.requests if u.startswith("http")}
    assert requested <= {"/", "/files/0"}
