"""A page that will freeze, run as its own process by the keepalive test (no tests here):
`python frozen_page.py PORT TOKEN` says hello with a client_id, takes the lease, holds the
interlock with heartbeats every 50 ms and prints `controller` once it holds both; the test then
stops the process (SIGSTOP): its socket stays open, nothing answers the server's pings."""

from __future__ import annotations

import json
import sys
import time

from websockets.sync.client import connect

HELLO = {"type": "hello", "v": 1, "width": 1000, "height": 700, "px_per_mm": 4, "dpr": 1}


def main(port: int, token: str) -> None:
    url = f"ws://127.0.0.1:{port}/ws?token={token}"
    with connect(url, open_timeout=60, ping_interval=None) as ws:
        ws.send(json.dumps({**HELLO, "type": "hello", "t": 0, "client_id": "frozen-page"}))
        ws.send(json.dumps({"type": "control", "t": 1, "take": True}))
        told = False
        while True:
            t = time.monotonic() * 1000.0
            if not told:  # until the robot is initialised and the interlock holds
                ws.send(json.dumps({"type": "interlock", "t": t, "engaged": True}))
            ws.send(json.dumps({"type": "heartbeat", "t": t}))
            try:
                while True:
                    frame = json.loads(ws.recv(timeout=0.05))
                    held = frame["type"] == "state" and frame["interlock"]
                    if held and frame["role"] == "controller" and not told:
                        print("controller", flush=True)
                        told = True
            except TimeoutError:
                pass


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
