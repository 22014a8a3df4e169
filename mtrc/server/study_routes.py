"""The study routes (docs/study.md "Server"): the supervisor's page and the desk's JSON API.

- ``GET /study?token=T``: the supervisor's page (``web/study.html``).
- ``GET /study/api/state``: the desk's state for the supervisor's page.
- ``GET /study/api/tablet``: what the operator's tablet shows (task and timer, or the
  questionnaire that is due); ``{}`` outside a study.
- ``POST /study/api/ACTION`` with a JSON object: ``create {plan}``, ``select {study}``,
  ``enroll {code}``, ``choose {code}``, ``start``, ``stop {outcome?}``, ``abort``,
  ``mark {trial, outcome}``, ``note {text}``, ``answer {questionnaire, values}``.

Every route needs the pairing token (query or the page's cookie). A refused action answers 409
with ``{"error": sentence}`` and changes nothing; a malformed body 400. The store is
``server.record_dir / studies.sqlite``, opened at the first request: a foreign or damaged
file answers every request with its one line (503). While a trial runs, a task samples the
scene for the automatic success rule at ``SAMPLE_HZ``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final, Protocol

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, JSONResponse, Response

from mtrc.errors import BadMessageError, MtrcError
from mtrc.study.desk import StudyDesk
from mtrc.study.errors import StudyStoreError
from mtrc.study.store import STORE_NAME, Outcome, StudyStore

SAMPLE_HZ: Final = 10.0
"""How often the running trial's success rule is judged [Hz]."""


class ServedLike(Protocol):
    """What the routes need of ``mtrc.server.app.Served``."""

    settings: Any
    token: str
    clock: Any
    runtime: Any
    hub: Any


def _log_file(served: ServedLike, record_dir: Path) -> str | None:
    hub = served.hub
    controller = None if hub is None else hub.controller
    log = None if controller is None else controller.log
    if log is None:
        return None
    path = Path(log.path)
    with contextlib.suppress(ValueError):
        return str(path.relative_to(record_dir))
    return str(path)


def _scene(served: ServedLike) -> Any:
    """``state.scene`` as JSON (``{objects, detail}``), None without a physics backend."""
    runtime = served.runtime
    scene = None if runtime is None else runtime.snapshot().scene
    return None if scene is None else scene.model_dump(mode="json")


def study_router(
    served: ServedLike,
    web_dir: Path,
    token_ok: Callable[[Request], bool],
    forbidden: Callable[[], Response],
) -> APIRouter:
    """The study routes of ``served`` (module docstring); ``token_ok`` checks a request's
    pairing token, ``forbidden`` is the page shown without it."""
    router = APIRouter()
    record_dir = Path(served.settings.server.record_dir)
    desk: list[StudyDesk] = []
    sampler: list[asyncio.Task[None]] = []

    def the_desk() -> StudyDesk:
        if not desk:
            store = StudyStore.in_directory(record_dir)
            desk.append(
                StudyDesk(
                    store,
                    now=served.clock.now,
                    log_file=lambda: _log_file(served, record_dir),
                    scene=lambda: _scene(served),
                    settle_s=served.settings.gesture.settle_s,
                )
            )
        return desk[0]

    async def sample() -> None:
        period = 1.0 / SAMPLE_HZ
        while desk and desk[0].running() is not None:
            desk[0].sample()
            await asyncio.sleep(period)

    def keep_sampling() -> None:
        if not sampler or sampler[0].done():
            sampler[:] = [asyncio.create_task(sample(), name="mtrc-study-sample")]

    def answer(
        request: Request, act: Callable[[StudyDesk], Any], empty: Any = None
    ) -> JSONResponse:
        if not token_ok(request):
            return JSONResponse({"error": "pairing token needed"}, status_code=403)
        if empty is not None and not desk and not (record_dir / STORE_NAME).exists():
            return JSONResponse(empty)  # no study here: reading makes no store
        try:
            the = the_desk()
            result = act(the)
        except StudyStoreError as error:
            return JSONResponse({"error": error.detail}, status_code=503)
        except BadMessageError as error:
            return JSONResponse({"error": error.detail}, status_code=400)
        except MtrcError as error:
            return JSONResponse({"error": error.detail}, status_code=409)
        if the.running() is not None:
            keep_sampling()
        return JSONResponse(result, headers={"Cache-Control": "no-store"})

    @router.get("/study")
    async def study_page(request: Request) -> Response:
        if not token_ok(request):
            return forbidden()
        return FileResponse(web_dir / "study.html", headers={"Cache-Control": "no-store"})

    @router.get("/study/api/state")
    async def study_state(request: Request) -> JSONResponse:
        return answer(request, lambda d: d.state(), empty={"studies": [], "study": None})

    @router.get("/study/api/tablet")
    async def study_tablet(request: Request) -> JSONResponse:
        return answer(request, lambda d: d.tablet(), empty={})

    @router.post("/study/api/{action}")
    async def study_action(action: str, request: Request) -> JSONResponse:
        if action not in ACTIONS:
            return JSONResponse({"error": f"no study action {action!r}"}, status_code=404)
        body = await _body(request)
        if isinstance(body, str):
            return JSONResponse({"error": body}, status_code=400)

        def run(d: StudyDesk) -> Any:
            _act(d, action, body)
            return d.state()

        return answer(request, run)

    return router


ACTIONS: Final = frozenset(
    ("create", "select", "enroll", "choose", "start", "stop", "abort", "mark", "note", "answer")
)


def _act(desk: StudyDesk, action: str, body: dict[str, Any]) -> None:
    """Do ``action`` (one of ``ACTIONS``) with the fields of ``body``."""
    if action == "create":
        desk.create(_text(body, "plan"))
    elif action == "select":
        desk.select(_text(body, "study"))
    elif action == "enroll":
        desk.enroll(_text(body, "code"))
    elif action == "choose":
        desk.choose(_text(body, "code"))
    elif action == "start":
        desk.start()
    elif action == "stop":
        desk.stop(_outcome(body, required=False))
    elif action == "abort":
        desk.abort()
    elif action == "mark":
        outcome = _outcome(body)
        assert outcome is not None  # required
        desk.mark(_int(body, "trial"), outcome)
    elif action == "note":
        desk.note(_text(body, "text"))
    else:
        desk.answer(_text(body, "questionnaire"), _values(body))


class BadBodyError(BadMessageError):
    """A study action's field is missing or of the wrong kind."""


async def _body(request: Request) -> dict[str, Any] | str:
    raw = await request.body()
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        return "the body is not JSON"
    return body if isinstance(body, dict) else "the body is not a JSON object"


def _text(body: dict[str, Any], key: str) -> str:
    value = body.get(key)
    if not isinstance(value, str) or not value.strip():
        raise BadBodyError(f"{key}: text needed")
    return value


def _int(body: dict[str, Any], key: str) -> int:
    value = body.get(key)
    if not isinstance(value, int) or isinstance(value, bool):
        raise BadBodyError(f"{key}: a whole number needed")
    return value


def _outcome(body: dict[str, Any], *, required: bool = True) -> Outcome | None:
    value = body.get("outcome")
    if value is None and not required:
        return None
    if value == "success":
        return "success"
    if value == "failure":
        return "failure"
    raise BadBodyError("outcome: success or failure")


def _values(body: dict[str, Any]) -> dict[str, float]:
    values = body.get("values")
    if not isinstance(values, dict) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values.values()
    ):
        raise BadBodyError("values: an object of numbers needed")
    return {str(k): float(v) for k, v in values.items()}
