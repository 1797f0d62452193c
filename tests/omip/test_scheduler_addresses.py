"""``--scheduler`` pointed at something that is not a Dask scheduler: one line, exit 2, within
the connection deadline, and nothing else on stderr (no traceback, no ignored exceptions)."""

from __future__ import annotations

import gc
import http.server
import socket
import socketserver
import threading
import time

import pytest

from omip.studies import sweeps as S
from tests.values import exit_status, no_hang

pytest.importorskip("distributed")


def _banner_service() -> int:
    """A service that greets every connection with bytes of its own (as SSH does)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def serve() -> None:
        while True:
            conn, _ = server.accept()
            conn.sendall(b"\xff" * 64 + b"SSH-2.0-OpenSSH_9.2\r\n")
            time.sleep(0.2)
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    return server.getsockname()[1]


def _http_service() -> int:
    """An HTTP server: it waits for a request that a Dask client never sends."""
    server = socketserver.TCPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server.server_address[1]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def services() -> dict[str, str]:
    http, banner = _http_service(), _banner_service()
    return {"banner": f"tcp://127.0.0.1:{banner}", "http": f"tcp://127.0.0.1:{http}",
            "closed": f"tcp://127.0.0.1:{_closed_port()}",
            "tls": f"tls://127.0.0.1:{http}", "ucx": f"ucx://127.0.0.1:{http}"}


@pytest.mark.parametrize("kind", ["banner", "http", "closed", "tls", "ucx"])
@pytest.mark.parametrize("command", ["sweep", "compare"])
def test_not_a_scheduler_is_one_line_and_exit_2(services, kind, command, tmp_path,
                                                 monkeypatch, capsys):
    monkeypatch.setattr(S, "CONNECT_DEADLINE", 2.0)
    address = services[kind]
    argv = (["sweep", "--random", "4", "--chunk", "2", "--controller", "lqr"]
            if command == "sweep" else ["compare", "--runs", "10", "--nmpc-runs", "0"])
    # the 2 s deadline holds whatever the peer does: without it the call waits for dask's own
    # connect timeout (30 s), or for ever on a peer that never answers; 20 s is a hang
    with no_hang(20):
        status = exit_status([*argv, "--out", str(tmp_path / "o"), "--scheduler", address,
                              "--no-progress"])
    gc.collect()  # a half-built client collected now would print its ignored exceptions
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1, err
    assert address in err
    assert "Traceback" not in err
