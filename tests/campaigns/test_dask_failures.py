"""Issue 17 (12-14): a Dask address that is not a usable scheduler is one line within a stated time.

Only addresses on 127.0.0.1, served by a socket server the test starts: one
that accepts and stays silent (the client hung for as long as the peer kept
the socket), one that answers garbage (Dask read it as a frame length and
failed to allocate exabytes). Bounded by :data:`campaigns.execute.CONNECT_TIMEOUT_S`.
"""

from __future__ import annotations

import socket
import threading
import time

import pytest

from campaigns.execute import CONNECT_GRACE_S, CONNECT_TIMEOUT_S, SchedulerError, _client

#: Slack for a loaded 2-core machine on top of the stated connection deadline.
SLACK_S = 10.0
#: Bytes a garbage server sends on every connection (read by Dask as frame lengths).
GARBAGE = b"\xff" * 4096


class Server:
    """A TCP server on 127.0.0.1 that accepts and either stays silent or sends garbage."""

    def __init__(self, garbage):
        self.garbage = garbage
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)  # the accept loop looks at `stop` this often
        self.port = self.sock.getsockname()[1]
        self.conns = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.conns.append(conn)
            if self.garbage:
                try:
                    conn.sendall(GARBAGE)
                except OSError:
                    pass

    def close(self):
        self.stop.set()
        self.thread.join(5)
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_unusable_scheduler_is_one_error_within_deadline(garbage):
    server = Server(garbage)
    address = f"tcp://127.0.0.1:{server.port}"
    try:
        t0 = time.monotonic()
        with pytest.raises(SchedulerError) as info:
            _client(None, address)
        elapsed = time.monotonic() - t0
    finally:
        server.close()
    assert elapsed < CONNECT_TIMEOUT_S + CONNECT_GRACE_S + SLACK_S, elapsed
    message = str(info.value)
    assert message.startswith(f"--scheduler = {address!r}: ") and "\n" not in message
    assert "dask scheduler" in message


def test_cli_silent_scheduler_one_line(tmp_path, capsys):
    from formation.cli import main

    server = Server(False)
    try:
        rc = main(["ensemble", "paper", "--duration", "2", "--semantics", "sampled", "--runs", "4",
                   "--scheduler", f"tcp://127.0.0.1:{server.port}", "--out", str(tmp_path / "e"),
                   "--no-progress"])
    finally:
        server.close()
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("formation ensemble: error: --scheduler = "), err
