"""A flooding client, run as its own process by the attack tests (no tests here):
`python flooder.py PORT TOKEN` connects, says hello and then sends heartbeats as fast as it can
until the server closes the socket; it prints `{"code": CLOSE_CODE, "sent": FRAMES, "seconds":
FROM_THE_FIRST_FRAME_TO_THE_CLOSE}`."""

from __future__ import annotations

import json
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

HELLO = {"type": "hello", "t": 0, "v": 1, "width": 1000, "height": 700, "px_per_mm": 4, "dpr": 1}


def main(port: int, token: str) -> None:
    sent = 0
    code: int | None = None
    with connect(f"ws://127.0.0.1:{port}/ws?token={token}", open_timeout=60) as ws:
        ws.send(json.dumps(HELLO))
        start = time.monotonic()
        try:
            while True:
                sent += 1
                ws.send(f'{{"type":"heartbeat","t":{sent}}}')
        except ConnectionClosed as closed:
            code = closed.rcvd.code if closed.rcvd is not None else None
        seconds = time.monotonic() - start
    print(json.dumps({"code": code, "sent": sent, "seconds": seconds}), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
