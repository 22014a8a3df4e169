# MTRC_SERVER__PUBLIC_URL=http://THIS-PC:8000 docker compose -f docker/compose.yaml up
# The page is at the printed http://.../?token=TOKEN (with a QR code). Inside the container the
# server sees only its own network address (172.x), which no tablet can reach: set
# MTRC_SERVER__PUBLIC_URL (`server.public_url`) to the address the tablet uses for this machine,
# and the banner and QR code show that. The 3D view is served through the same port at /viewer/
# (viser's own port stays on the container's loopback, so it is not published).
# The pairing token is made on the first start and kept in the volume (/app/logs/pairing-token),
# so the tablet's address stays valid across restarts; MTRC_SERVER__TOKEN sets one instead.
# No image registry (e.g. offline lab): build the base from Debian packages with
# tools/docker-base.sh and pass it as BASE_IMAGE (README, "In a container").
services:
  mtrc:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        BASE_IMAGE: ${MTRC_BASE_IMAGE:-python:3.11.14-slim-bookworm}
    image: mtrc:latest
    command: ["mtrc", "serve", "--host", "0.0.0.0", "--port", "8000", "--record", "/app/logs"]
    ports:
      - "${MTRC_PORT:-8000}:8000"   # page, websocket (/ws) and 3D view (/viewer/)
    environment:   # passed on from the shell running compose when set there
      - MTRC_SERVER__PUBLIC_URL
      - MTRC_SERVER__TOKEN
    volumes:
      - mtrc-logs:/app/logs   # session logs and the pairing token
    healthcheck:
      test: ["CMD", "python3", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status == 200 else 1)"]
      interval: 10s
      timeout: 3s
      retries: 5
      start_period: 15s
    stop_signal: SIGTERM
    stop_grace_period: 10s
    restart: unless-stopped

volumes:
  mtrc-logs: {}
