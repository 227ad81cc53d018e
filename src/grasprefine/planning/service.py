"""``grasprefine serve``: the planner of ``grasprefine plan`` as a local HTTP service for a robot's computer.

Endpoints (FastAPI; the OpenAPI schema at ``/openapi.json``, a browsable one at ``/docs``):

* ``POST /plan``: a JSON body (:class:`PlanRequest`: the depth file's bytes in base64, the camera file's JSON,
  optionally the camera-to-robot transform and the planner's options) answered with the document of
  ``plan --json`` less what names files on the server (``depth``, ``overlay``, the reconstruction's ``mesh``);
* ``GET /health``: ``status``, plans ``running`` and ``waiting``, the service's ``threads`` and ``queue``.

At most ``threads`` plans run at once (one thread each) and ``queue`` more wait; a request beyond that is answered
at once with 503 and ``Retry-After``. A body larger than ``max_request_bytes`` is refused with 413 before it is read
in full. Every error is a JSON object with one line, ``{"error": "…"}``: 400 for a bad request or capture, 413, 422
when the capture holds nothing to grasp (:class:`~grasprefine.planning.PlanError`), 503 when busy, 500 (the
traceback goes to the server's log, never to the client), 404 and 405 for other paths and methods. A request whose
client left while it waited is not planned (499). No request names a file on the server.
"""

from __future__ import annotations

import base64
import binascii
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import anyio
import numpy as np
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from grasprefine import __version__
from grasprefine.labeling.capture import Capture, CaptureError, capture_from, rigid_transform
from grasprefine.objectives import make_objective
from grasprefine.planning.plan import METHODS, PlanConfig, PlanError, plan_capture, unused_simulation_refusal
from grasprefine.sim import SimConfig
from grasprefine.sim.worlds import WORLDS

log = logging.getLogger("grasprefine.service")


@dataclass(frozen=True)
class ServiceConfig:
    """How the service runs.

    Attributes:
        threads: plans computed at once, one thread of the service's process each.
        queue: plans that may wait for a thread; a request beyond ``threads + queue`` is answered "busy".
        max_request_bytes: largest request body accepted, bytes (a 640 × 480 16-bit PNG is ≈ 0.3 MB; its
            base64 a third more).
        sim: the simulator settings plans start from (world, gripper); a request may choose the world.
    """

    threads: int = 1
    queue: int = 2
    max_request_bytes: int = 16 * 1024 * 1024
    sim: SimConfig = field(default_factory=lambda: SimConfig(world="realistic"))

    def __post_init__(self) -> None:
        if self.threads < 1 or self.queue < 0 or self.max_request_bytes < 1:
            raise ValueError("threads must be at least 1, queue non-negative and max_request_bytes positive")


class PlanRequest(BaseModel):
    """What ``POST /plan`` takes: one capture and the planner's options (those of ``grasprefine plan``)."""

    model_config = ConfigDict(extra="forbid")

    depth: str = Field(description="The depth file's bytes, base64: a 16-bit PNG in millimetres or a .npy in metres.")
    depth_format: Literal["png", "npy"] = Field("png", description="Which of the two the depth is.")
    camera: dict[str, Any] = Field(description="The camera file's JSON: fx, fy, cx, cy and height_m or pose.")
    extrinsics: list[list[float]] | None = Field(None, description="4×4 camera-to-robot transform, metres.")
    world: str | None = Field(None, description=f"World the grasps are judged in: {', '.join(WORLDS)}.")
    method: str = Field(PlanConfig.method, description=f"How grasps are judged: {', '.join(METHODS)}.")
    top: int = Field(PlanConfig.top, ge=1, le=20, description="Grasps returned, best first.")
    budget: int = Field(
        PlanConfig.budget,
        ge=0,
        le=5000,
        description=f"Uncertainty samples of the refinement (0: none, else ≥ {make_objective('robust').min_budget}).",
    )
    seed: int = Field(0, ge=0, description="Seed of the uncertainty samples and the refiner.")
    mass_kg: float | None = Field(None, gt=0, description="The object's mass if known, kilograms.")
    friction: float | None = Field(None, gt=0, description="The object's sliding friction if known.")


def error(status: int, message: str, headers: dict[str, str] | None = None) -> JSONResponse:
    """The one-line error answer."""
    return JSONResponse({"error": message}, status_code=status, headers=headers)


class BodyLimit:
    """ASGI middleware refusing request bodies above ``limit`` bytes with 413: at once when the declared
    ``Content-Length`` exceeds it, else as soon as the bytes received do (a chunked body is read here, up to the
    limit, and handed on whole)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers", [])).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await error(413, f"request body of {int(declared)} bytes exceeds the limit of {self.limit}")(
                scope, receive, send
            )
            return
        chunks, received = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return  # the client is gone: nothing to answer
            chunks.append(message.get("body", b""))
            received += len(chunks[-1])
            if received > self.limit:
                await error(413, f"request body exceeds the limit of {self.limit} bytes")(scope, receive, send)
                return
            if not message.get("more_body", False):
                break
        body, handed = b"".join(chunks), False

        async def replay() -> Message:
            nonlocal handed
            if handed:
                return await receive()  # after the body: the disconnect, when it comes
            handed = True
            return {"type": "http.request", "body": body, "more_body": False}

        await self.app(scope, replay, send)


def make_app(config: ServiceConfig | None = None) -> FastAPI:
    """The service's application (serve it with uvicorn, as ``grasprefine serve`` does)."""
    config = config or ServiceConfig()
    app = FastAPI(
        title="grasprefine planner",
        version=__version__,
        summary="Ranked, refined parallel-jaw grasps from one overhead depth capture, with no model of the object.",
    )
    limiter = anyio.CapacityLimiter(config.threads)
    state = {"running": 0, "waiting": 0}

    @app.exception_handler(RequestValidationError)
    async def invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        first = exc.errors()[0] if exc.errors() else {"loc": (), "msg": "invalid request"}
        where = ".".join(str(part) for part in first.get("loc", ()) if part != "body")
        return error(400, f"{where}: {first.get('msg')}" if where else str(first.get("msg")))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        return error(exc.status_code, str(exc.detail), getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def internal(_: Request, exc: Exception) -> JSONResponse:
        log.exception("plan failed", exc_info=exc)
        return error(500, f"internal error ({type(exc).__name__}); the service's log has the details")

    @app.get("/health")
    async def health() -> dict[str, Any]:
        """Whether the service is up, and how busy."""
        return {"status": "ok", **state, "threads": config.threads, "queue": config.queue, "version": __version__}

    @app.post("/plan", responses={400: {}, 413: {}, 422: {}, 503: {}})
    async def plan(body: PlanRequest, request: Request) -> Any:
        """Plan one capture: the document of ``grasprefine plan --json`` (less file names)."""
        if state["running"] + state["waiting"] >= config.threads + config.queue:
            busy = f"busy: {state['running']} plans running and {state['waiting']} waiting; try again shortly"
            return error(503, busy, {"Retry-After": "5"})
        state["waiting"] += 1
        started = False
        try:
            try:
                capture, plan_config, sim_config, extrinsics = await anyio.to_thread.run_sync(_parse, body, config)
            except (CaptureError, ValueError) as exc:
                return error(400, str(exc))
            async with limiter:
                state["waiting"] -= 1
                started = True
                state["running"] += 1
                try:
                    if await request.is_disconnected():  # gave up while waiting: its thread goes to the next
                        return error(499, "the client disconnected before its plan started")
                    result = await anyio.to_thread.run_sync(
                        lambda: plan_capture(capture, plan_config, sim_config, extrinsics)
                    )
                except CaptureError as exc:
                    return error(400, str(exc))
                except PlanError as exc:
                    return error(422, str(exc))
                finally:
                    state["running"] -= 1
        finally:
            if not started:  # refused, or cancelled, before a thread took it
                state["waiting"] -= 1
        document = result.to_dict()
        if document["reconstruction"] is not None:
            document["reconstruction"].pop("mesh", None)
        return document

    app.add_middleware(BodyLimit, limit=config.max_request_bytes)
    return app


def _parse(body: PlanRequest, config: ServiceConfig) -> tuple[Capture, PlanConfig, SimConfig, np.ndarray | None]:
    """The request's capture and settings; CaptureError or ValueError naming the field."""
    try:
        depth = base64.b64decode(body.depth, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise ValueError(f"depth: not base64 ({exc})") from exc
    capture = capture_from(depth, f".{body.depth_format}", body.camera, Path("depth"), Path("camera"))
    extrinsics = None
    if body.extrinsics is not None:
        extrinsics = rigid_transform(Path("extrinsics"), body.extrinsics, "the camera-to-robot transform")
    world = body.world or config.sim.world
    if world not in WORLDS:
        raise ValueError(f"world: choose one of {', '.join(WORLDS)}, got {world!r}")
    if body.method not in METHODS:
        raise ValueError(f"method: choose one of {', '.join(METHODS)}, got {body.method!r}")
    unused = unused_simulation_refusal(body.method, sorted(body.model_fields_set & {"budget", "mass_kg", "friction"}))
    if unused is not None:
        raise ValueError(unused)
    options = body.model_dump(include={"method", "budget", "top", "seed", "mass_kg", "friction"})
    return capture, PlanConfig(workers=1, **options), replace(config.sim, world=world), extrinsics
