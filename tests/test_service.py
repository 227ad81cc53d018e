"""``grasprefine serve`` on loopback: health and schema, a plan, concurrent clients beyond capacity, malformed,
oversized and truncated requests; after each the service is up and answers a valid request."""

from __future__ import annotations

import base64
import io
import json
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import cv2
import httpx
import numpy as np
import pytest
import uvicorn
from test_readme_json import readme_keys

from grasprefine.planning.service import ServiceConfig, make_app
from grasprefine.sim import GraspSimulator, SimConfig

TIMEOUT_S = 120.0
"""Longest a test waits for one answer (a plan of the box takes seconds)."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def service():
    """The service on a free loopback port: one plan at a time, no queue, a 1 MiB body limit, the paper world."""
    config = ServiceConfig(threads=1, queue=0, max_request_bytes=1024 * 1024, sim=SimConfig())
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(make_app(config), host="127.0.0.1", port=port, log_level="error"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started
    yield f"http://127.0.0.1:{port}", port
    server.should_exit = True
    thread.join(timeout=10)


@pytest.fixture(scope="module")
def box_request() -> dict:
    """A plan request for a rendered box: its depth as a 16-bit PNG in millimetres, its camera, the quickest
    settings."""
    sim = GraspSimulator("box:0.06x0.04x0.03")
    png = cv2.imencode(".png", np.round(sim.image.depth * 1000).astype(np.uint16))[1].tobytes()
    camera = sim.camera
    settings = {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy, "pixel_origin": "corner"}
    return {
        "depth": base64.b64encode(png).decode(),
        "depth_format": "png",
        "camera": settings | {"height_m": 0.7},
        "top": 1,
        "budget": 0,
    }


def post(url: str, body) -> httpx.Response:
    content = body if isinstance(body, bytes) else json.dumps(body).encode()
    headers = {"Content-Type": "application/json"}
    return httpx.post(f"{url}/plan", content=content, headers=headers, timeout=TIMEOUT_S)


def assert_up_and_planning(url: str, request: dict) -> None:
    answer = post(url, request)
    assert answer.status_code == 200, answer.text
    assert answer.json()["grasps"]


def test_health_and_schema(service):
    url, _ = service
    health = httpx.get(f"{url}/health", timeout=10).json()
    assert health["status"] == "ok" and health["threads"] == 1 and health["queue"] == 0
    assert set(health) == readme_keys()["serve"].keys
    schema = httpx.get(f"{url}/openapi.json", timeout=10).json()
    assert "/plan" in schema["paths"] and "/health" in schema["paths"]
    assert "PlanRequest" in schema["components"]["schemas"]


def test_a_plan_is_the_documented_document_less_server_files(service, box_request):
    url, _ = service
    answer = post(url, box_request)
    assert answer.status_code == 200, answer.text
    document = answer.json()
    assert set(document) == readme_keys()["plan"].keys - {"depth", "overlay"}
    assert "mesh" not in document["reconstruction"]
    assert document["world"] == "paper" and len(document["grasps"]) == 1
    assert document["grasps"][0]["p"] >= 0.9


def test_concurrent_clients_beyond_capacity_are_told_busy_and_the_rest_answered(service, box_request):
    url, _ = service
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda _: post(url, box_request), range(4)))
    codes = sorted(a.status_code for a in answers)
    assert set(codes) <= {200, 503} and 200 in codes and 503 in codes  # one plan at a time, no queue
    for busy in (a for a in answers if a.status_code == 503):
        assert busy.json()["error"].startswith("busy:") and busy.headers["Retry-After"] == "5"
    assert_up_and_planning(url, box_request)


@pytest.mark.parametrize(
    ("body", "status", "message"),
    [
        (b"{not json", 400, "JSON decode error"),
        ({"camera": {}}, 400, "depth: Field required"),
        ({"depth": "not base64!", "camera": {"fx": 1}}, 400, "depth: not base64"),
        ("extra", 400, "path: Extra inputs are not permitted"),
        ("no intrinsics", 400, "camera: lacks the intrinsics fy, cx, cy (pixels)"),
        ("table", 400, "depth: no object stands above the table plane"),
        ("bad extrinsics", 400, "extrinsics: the camera-to-robot transform must be a 4×4 rigid"),
        ("network budget", 400, "budget: method network simulates nothing (these do: reconstruct, network-first"),
        ("oversized", 413, "exceeds the limit of 1048576"),
    ],
)
def test_bad_requests_get_one_line_and_a_4xx(service, box_request, body, status, message):
    url, _ = service
    if body == "extra":
        body = box_request | {"path": "/etc/passwd"}
    elif body == "no intrinsics":
        body = box_request | {"camera": {"fx": 500.0, "height_m": 0.7}}
    elif body == "table":
        table = io.BytesIO()
        np.save(table, np.full((48, 64), 0.7, dtype=np.float32))
        camera = box_request["camera"] | {"fx": 57.9, "fy": 57.9, "cx": 32.0, "cy": 24.0}
        body = box_request | {"depth": base64.b64encode(table.getvalue()).decode(), "depth_format": "npy"}
        body["camera"] = camera
    elif body == "bad extrinsics":
        body = box_request | {"extrinsics": [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]}
    elif body == "network budget":  # box_request sets a budget
        body = box_request | {"method": "network"}
    elif body == "oversized":
        body = box_request | {"depth": "A" * (2 * 1024 * 1024)}
    answer = post(url, body)
    assert answer.status_code == status, answer.text
    assert set(answer.json()) == {"error"} and message in answer.json()["error"]
    assert "\n" not in answer.json()["error"] and "Traceback" not in answer.text
    assert_up_and_planning(url, box_request)


def test_a_chunked_body_over_the_limit_and_an_unknown_path_get_one_line(service, box_request):
    url, _ = service

    def chunks():
        for _ in range(3):
            yield b"x" * (512 * 1024)  # 1.5 MiB in all, no Content-Length

    answer = httpx.post(f"{url}/plan", content=chunks(), headers={"Content-Type": "application/json"}, timeout=30)
    assert answer.status_code == 413 and answer.json() == {"error": "request body exceeds the limit of 1048576 bytes"}
    missing = httpx.get(f"{url}/nowhere", timeout=10)
    assert missing.status_code == 404 and set(missing.json()) == {"error"}
    assert_up_and_planning(url, box_request)


def test_a_client_that_disconnects_mid_request_leaves_the_service_up(service, box_request):
    url, port = service
    body = json.dumps(box_request).encode()
    with socket.create_connection(("127.0.0.1", port), timeout=10) as raw:
        head = "POST /plan HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        head += f"Content-Length: {len(body)}"
        raw.sendall(head.encode() + b"\r\n\r\n" + body[: len(body) // 2])  # half the body, then gone
    with socket.create_connection(("127.0.0.1", port), timeout=10) as raw:
        raw.sendall(b"POST /plan HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # headers never finished
    with socket.create_connection(("127.0.0.1", port), timeout=10) as raw:
        raw.sendall(head.encode() + b"\r\n\r\n" + body)  # a whole request, gone before its plan is answered
        time.sleep(0.5)
    assert httpx.get(f"{url}/health", timeout=10).json()["status"] == "ok"
    deadline = time.monotonic() + TIMEOUT_S  # the abandoned plan may still hold the one thread for a while
    while httpx.get(f"{url}/health", timeout=10).json()["running"] and time.monotonic() < deadline:
        time.sleep(0.2)
    assert_up_and_planning(url, box_request)
