"""The estimator verbs and ``use`` as Foxglove services (JSON requests and responses).

=========================  =================================================  ==========
service                    request                                            CLI
=========================  =================================================  ==========
twomass/estimator/list     ``{}``                                             estimator list
twomass/estimator/start    ``{"name": "kalman", "model": ..., "params": {}}``  estimator start
twomass/estimator/stop     ``{"name": "kalman"}``                             estimator stop
twomass/estimator/reload   ``{"name": "nn_ff", "model": "retrained/"}``       estimator reload
twomass/use                ``{"name": "kalman"}``                             use
=========================  =================================================  ==========

Every response is ``{"ok": true|false, "message": ...}`` (list adds ``"estimators"``,
the records of ``estimator list --json``). Each runs ``twomass_nodes.verbs`` on the
viewer's worker node, so it does what the CLI verb does; a refusal is ``ok: false`` with
the CLI's one-line reason, and a malformed request is refused the same way. Paths of
``model`` are the viewer's: relative ones are taken from the folder it was started in.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import foxglove
from rclpy.executors import Executor
from rclpy.node import Node

from twomass_common.errors import ConfigError, TwomassError
from twomass_nodes import verbs
from twomass_nodes.operate.access import Access
from twomass_nodes.operate.worker import Busy, RosWorker
from twomass_nodes.paramclient import value_text

__all__ = ["SERVICES", "make_services"]

_EXTRA = 30.0  # s a call may take beyond the verb's own timeout (discovery, lifecycle)
_NAME = {"type": "string", "description": "estimator name (true, none or an estimator "
         "for use)"}
_MODEL = {"type": "string", "description": "model file or folder (the viewer's paths)"}
_PARAMS = {"type": "object", "description": "node parameters, as -p KEY:=VALUE",
           "additionalProperties": {"type": ["number", "string", "boolean", "array"]}}
_RESPONSE = {"type": "object", "required": ["ok", "message"], "properties": {
    "ok": {"type": "boolean"}, "message": {"type": "string"},
    "estimators": {"type": "array", "items": {"type": "object"}}}}


@dataclass(frozen=True)
class _Verb:
    name: str
    schema: dict[str, Any]
    run: Callable[[Node, Executor, dict[str, Any]], dict[str, Any]]
    timeout: float
    control: bool = True  # changes the run (refused on a read-only viewer)


def _obj(required: list[str], **props: Any) -> dict[str, Any]:
    return {"type": "object", "required": required, "properties": props,
            "additionalProperties": False}


def _list(node: Node, ex: Executor, req: dict[str, Any]) -> dict[str, Any]:
    from twomass_nodes import manage

    rows = [r.as_json() for r in manage.describe_all(node, ex)]
    names = ", ".join(f"{r['name']} ({r['state']}{', fed back' if r['fed_back'] else ''})"
                      for r in rows)
    return {"ok": True, "message": names or "no estimators in the running graph",
            "estimators": rows}


def _start(node: Node, ex: Executor, req: dict[str, Any]) -> dict[str, Any]:
    params = req.get("params") or {}
    pairs = [(str(k), value_text(v)) for k, v in params.items()]
    return {"ok": True, "message": verbs.start(node, ex, req["name"], model=req.get("model"),
                                               params=pairs)}


def _stop(node: Node, ex: Executor, req: dict[str, Any]) -> dict[str, Any]:
    return {"ok": True, "message": verbs.stop(node, ex, req["name"])}


def _reload(node: Node, ex: Executor, req: dict[str, Any]) -> dict[str, Any]:
    return {"ok": True, "message": verbs.reload(node, ex, req["name"], req["model"])}


def _use(node: Node, ex: Executor, req: dict[str, Any]) -> dict[str, Any]:
    return {"ok": True, "message": verbs.use(node, ex, req["name"])}


SERVICES = (
    _Verb("twomass/estimator/list", _obj([]), _list, 30.0, control=False),
    _Verb("twomass/estimator/start", _obj(["name"], name=_NAME, model=_MODEL, params=_PARAMS),
          _start, verbs.START_TIMEOUT),
    _Verb("twomass/estimator/stop", _obj(["name"], name=_NAME), _stop, verbs.USE_TIMEOUT),
    _Verb("twomass/estimator/reload", _obj(["name", "model"], name=_NAME, model=_MODEL),
          _reload, 30.0),
    _Verb("twomass/use", _obj(["name"], name=_NAME), _use, verbs.USE_TIMEOUT),
)


def _check(verb: _Verb, payload: bytes) -> dict[str, Any]:
    """The request as an object of the verb's schema; else a ConfigError saying what is wrong."""
    try:
        req = json.loads(payload or b"{}")
    except (ValueError, UnicodeDecodeError):
        raise ConfigError(f"{verb.name}: the request is not JSON (expected e.g. "
                          '{"name": "kalman"})') from None
    schema = verb.schema
    if not isinstance(req, dict):
        raise ConfigError(f"{verb.name}: expected a JSON object, got {type(req).__name__}")
    props = schema["properties"]
    extra = sorted(set(req) - set(props))
    if extra:
        raise ConfigError(f"{verb.name}: unknown field {extra[0]!r} (expected "
                          f"{', '.join(props) or 'none'})")
    for key in schema["required"]:
        if key not in req:
            raise ConfigError(f"{verb.name}: missing field {key!r}")
    for key, value in req.items():
        want = props[key]["type"]
        if want == "string" and not isinstance(value, str):
            raise ConfigError(f"{verb.name}: {key} must be a string, got {value!r}")
        if want == "object" and not isinstance(value, dict):
            raise ConfigError(f"{verb.name}: {key} must be an object of parameter values, "
                              f"got {value!r}")
    return req


def make_services(worker: RosWorker, access: Access,
                  status: Callable[[str, foxglove.websocket.StatusLevel], None]
                  ) -> list[foxglove.Service]:
    """The Foxglove services, each handled on ``worker`` (one call at a time)."""
    out = []
    for verb in SERVICES:
        schema = foxglove.ServiceSchema(
            name=verb.name,
            request=foxglove.MessageSchema(encoding="json", schema=foxglove.Schema(
                name=f"{verb.name}/Request", encoding="jsonschema",
                data=json.dumps(verb.schema).encode())),
            response=foxglove.MessageSchema(encoding="json", schema=foxglove.Schema(
                name=f"{verb.name}/Response", encoding="jsonschema",
                data=json.dumps(_RESPONSE).encode())))
        out.append(foxglove.Service(verb.name, schema=schema,
                                    handler=_handler(verb, worker, access, status)))
    return out


def _handler(verb: _Verb, worker: RosWorker, access: Access,
             status: Callable[[str, foxglove.websocket.StatusLevel], None]
             ) -> Callable[[foxglove.ServiceRequest], bytes]:
    def handle(request: foxglove.ServiceRequest) -> bytes:
        # On a thread of the SDK's; whatever happens, the client gets an answer.
        try:
            res = _serve(verb, worker, access, request)
        except Exception as exc:  # a fault of ours: still an answer, never the viewer's end
            res = {"ok": False, "message": f"{verb.name}: internal error: "
                   f"{type(exc).__name__}: {exc}"}
        if not res["ok"]:
            status(res["message"], foxglove.websocket.StatusLevel.Error)
        return json.dumps(res).encode()
    return handle


def _serve(verb: _Verb, worker: RosWorker, access: Access,
           request: foxglove.ServiceRequest) -> dict[str, Any]:
    why = access.refusal(request.client_id, f"call {verb.name}") if verb.control else None
    if why:
        return {"ok": False, "message": why}
    try:
        req = _check(verb, request.payload)
        return worker.call(lambda node, ex: verb.run(node, ex, req), verb.timeout + _EXTRA)
    except (TwomassError, Busy) as exc:
        return {"ok": False, "message": str(exc)}
    except TimeoutError:
        return {"ok": False, "message": f"{verb.name}: no result within "
                f"{verb.timeout + _EXTRA:g} s"}
