# mtrc in a container: the server with the simulated robot, the page and the 3D view on one port.
#   docker compose -f docker/compose.yaml up        (build context: the repository root)
# BASE_IMAGE: the pinned python image; where no image registry is reachable, a stand-in made
# from Debian packages (tools/docker-base.sh: the same Debian release with Debian's python3.11).
ARG BASE_IMAGE=python:3.11.14-slim-bookworm
FROM ${BASE_IMAGE}

# pip trusts the system's certificate store (with the stand-in base: also the building
# machine's own CAs, see tools/docker-base.sh), not only its own copy of the public ones.
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_CERT=/etc/ssl/certs/ca-certificates.crt \
    PATH=/opt/venv/bin:$PATH

# libgomp1: pinocchio's wheels link the OpenMP runtime, which slim images lack.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/*

# A user without privileges runs the server; it owns only the session logs.
RUN useradd --create-home --uid 1000 --shell /usr/sbin/nologin mtrc

# Dependencies first (exact versions from constraints.txt, into a virtual environment so that
# either base's Python works), in a layer that only pyproject.toml and constraints.txt change.
WORKDIR /app
COPY pyproject.toml constraints.txt ./
RUN python3 -m venv /opt/venv \
    && pip install -q "pip==26.3" \
    && python3 -c "import tomllib; print('\\n'.join(tomllib.load(open('pyproject.toml', 'rb'))\
['project']['dependencies']))" > /tmp/requirements.txt \
    && pip install -q -c constraints.txt -r /tmp/requirements.txt && rm /tmp/requirements.txt

# The package, installed editable so that web/, synergies/ and urdf/ are found beside it.
COPY README.md ./
COPY mtrc ./mtrc
COPY web ./web
COPY synergies ./synergies
COPY urdf ./urdf
COPY docker/entrypoint.sh /usr/local/bin/mtrc-entrypoint
RUN pip install -q --no-deps -e . \
    && chmod 755 /usr/local/bin/mtrc-entrypoint \
    && mkdir -p /app/logs && chown mtrc:mtrc /app/logs

USER mtrc
EXPOSE 8000
VOLUME ["/app/logs"]

# Slim images have no curl: the health check is Python.
HEALTHCHECK --interval=10s --timeout=3s --start-period=15s --retries=5 \
    CMD ["python3", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status == 200 else 1)"]

# The entrypoint checks that /app/logs is writable and keeps the pairing token there, then
# runs CMD. SIGTERM (docker stop) stops and holds the robot before the server exits.
ENTRYPOINT ["mtrc-entrypoint"]
STOPSIGNAL SIGTERM
CMD ["mtrc", "serve", "--host", "0.0.0.0", "--port", "8000", "--record", "/app/logs"]
