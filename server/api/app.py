"""The FastAPI application: routers, static pages, and the rigs' life cycle."""

from __future__ import annotations

import asyncio
import logging
from contextlib import asynccontextmanager
from importlib import resources
from pathlib import Path

import uvicorn
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import OperationalError

from server import __version__, offload
from server.api import (
    console_socket,
    courses,
    participant_forms,
    recordings,
    rest,
    signin,
    study,
    templates,
    watch_socket,
)
from server.api.http_guard import HttpGuard
from server.app import WristPilot
from server.config import ServerConfig
from server.control.priority import raise_web_loop
from server.control.rig import Rig
from server.db.engine import TextError, default_url, make_engine, session_factory
from server.db.pairing import PairingCodes
from server.recognition.datasets import DatasetError
from server.robots.factory import make_driver
from server.study.csv_format import CsvImportError
from server.study.questionnaires import QuestionnaireError
from server.study.study_store import StudyConflict, StudyError, StudyNotFound
from server.training.recordings import RecordingError, RecordingNotFound

log = logging.getLogger(__name__)
# Shipped inside the package (see pyproject.toml package-data), so an installed wheel
# serves them as a checkout does.
PACKAGE = Path(str(resources.files("server")))
WATCH_APP = PACKAGE / "watch_app"
WEB = PACKAGE / "web"


class RobotFirstServer(uvicorn.Server):
    """uvicorn, except that Ctrl-C (or SIGTERM) stops every robot before anything else:
    uvicorn would otherwise keep serving open sockets, a driving watch's among them,
    while it waits for connections to close."""

    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self.wristpilot: WristPilot = app.state.wristpilot
        self._loop: asyncio.AbstractEventLoop | None = None

    async def serve(self, sockets=None) -> None:  # noqa: ANN001
        self._loop = asyncio.get_running_loop()
        await super().serve(sockets)

    async def _stop_robots(self) -> None:
        for rig in self.wristpilot.rigs.values():
            await rig.set_estop(True)
            log.info("rig %s: robot stopped for shutdown", rig.name)

    def handle_exit(self, sig: int, frame) -> None:  # noqa: ANN001
        if self._loop is not None and not self.should_exit:
            self._loop.call_soon_threadsafe(lambda: asyncio.ensure_future(self._stop_robots()))
        super().handle_exit(sig, frame)


def create_app(config: ServerConfig) -> FastAPI:
    """The app for a config; the database must already be migrated (cli.serve does it)."""
    engine = make_engine(config.database_url or default_url(config.data_dir))
    state = WristPilot(config=config, sessions=session_factory(engine))

    @asynccontextmanager
    async def lifespan(app: FastAPI):  # noqa: ANN202
        for index, (name, spec) in enumerate(config.robots):
            rig = Rig(name, make_driver(spec), control_rate=config.control_rate,
                      settings=config.controller_settings(), on_gesture=state.log_gesture,
                      recordings=state.recordings, metrics=state.metrics)
            state.rigs[rig.name] = rig
            courses.setup_courses(state, rig)
            # The first rig may start with a given code (automation); the others draw one.
            state.pairing[rig.name] = PairingCodes(
                config.pairing_ttl, config.pairing_code if index == 0 else None)
        interrupted = await asyncio.to_thread(state.study.recover_interrupted)
        if interrupted:
            log.warning("trials %s were running when the server last stopped: marked "
                        "interrupted", interrupted)
        # The watch's samples arrive on this loop: it runs ahead of the machine's other
        # work where permitted, and /api/metrics shows how late it runs.
        raise_web_loop()
        state.metrics.probe_loop("web")
        for rig in state.rigs.values():
            await rig.start()
        try:
            yield
        finally:
            # Robots are stopped before anything else goes away.
            for rig in state.rigs.values():
                await rig.close()
            state.metrics.stop_probe("web")
            await state.interrupt_trials("the server was shut down during the trial")
            # The worker of heavy work (an export's encoding) goes with the app, rather
            # than holding the interpreter's exit until its piece is done.
            await asyncio.to_thread(offload.shutdown)
            engine.dispose()

    # No /docs or /redoc: their pages load scripts from a CDN, and labs are offline.
    app = FastAPI(title="WristPilot", version=__version__, lifespan=lifespan,
                  docs_url=None, redoc_url=None)
    app.state.wristpilot = state
    app.add_middleware(HttpGuard, metrics=state.metrics)
    # CORS is closed unless origins are named (--cors-origin): the console and the watch
    # page are served from here. A packaged Tizen app runs from its own origin; name it.
    if config.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(config.cors_origins),
                           allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
                           allow_headers=["Authorization", "Content-Type"])

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        fields = []
        for error in exc.errors():
            where = ".".join(str(part) for part in error["loc"] if part != "body")
            fields.append({"field": where, "message": error["msg"]})
        detail = "; ".join(f"{f['field']}: {f['message']}" for f in fields)
        return JSONResponse(status_code=422, content={"detail": detail, "errors": fields})

    @app.exception_handler(RecordingError)
    async def recording_error(_request: Request, exc: RecordingError) -> JSONResponse:
        status = 404 if isinstance(exc, RecordingNotFound) else 422
        return JSONResponse(status_code=status, content={"detail": str(exc)})

    @app.exception_handler(DatasetError)
    async def dataset_error(_request: Request, exc: DatasetError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": str(exc)})

    @app.exception_handler(StudyError)
    async def study_error(_request: Request, exc: StudyError) -> JSONResponse:
        status = 404 if isinstance(exc, StudyNotFound) else 409 if isinstance(
            exc, StudyConflict) else 422
        return JSONResponse(status_code=status, content={"detail": str(exc)})

    @app.exception_handler(TextError)
    async def text_error(_request: Request, exc: TextError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": str(exc)})

    @app.exception_handler(OperationalError)
    async def database_unavailable(_request: Request, exc: OperationalError) -> JSONResponse:
        # Locked, full or gone: the transaction was rolled back, so nothing half-saved.
        log.error("database unavailable: %s", exc.orig)
        return JSONResponse(status_code=503, headers={"Retry-After": "2"}, content={
            "detail": f"database: unavailable ({exc.orig}); nothing was changed, try again"})

    @app.exception_handler(OverflowError)
    async def number_too_large(request: Request, exc: OverflowError) -> JSONResponse:
        # An id or count in the request beyond what the database can bind (SQLite's
        # integers are 64-bit) reaches the driver as OverflowError: the client's error.
        log.warning("%s %s: number out of range: %s", request.method, request.url.path, exc)
        return JSONResponse(status_code=422, content={
            "detail": "a number in the request is too large (ids and counts are 64-bit "
                      "integers)"})

    @app.exception_handler(QuestionnaireError)
    async def questionnaire_error(_request: Request, exc: QuestionnaireError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": str(exc),
                                                      "field": exc.field})

    @app.exception_handler(CsvImportError)
    async def csv_error(_request: Request, exc: CsvImportError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": str(exc), "row": exc.row,
                                                      "column": exc.column,
                                                      "message": exc.message})

    app.include_router(rest.router)
    app.include_router(courses.router)
    app.include_router(signin.router)
    app.include_router(recordings.router)
    app.include_router(templates.router)
    app.include_router(study.router)
    app.include_router(participant_forms.router)
    app.include_router(watch_socket.router)
    app.include_router(console_socket.router)

    @app.get("/", include_in_schema=False)
    def root() -> RedirectResponse:
        return RedirectResponse("/console/")

    @app.get("/watch", include_in_schema=False)
    def watch_redirect() -> RedirectResponse:
        return RedirectResponse("/watch/")

    @app.get("/console", include_in_schema=False)
    def console_redirect() -> RedirectResponse:
        return RedirectResponse("/console/")

    app.mount("/watch/", StaticFiles(directory=WATCH_APP, html=True), name="watch")
    app.mount("/console/", StaticFiles(directory=WEB, html=True), name="console")
    return app
