"""Exceptions of the granlab client: one class per kind of failure.

They mirror the CLI's exit codes (client/status_map.h):

=====================  ========================================  ============
class                  when                                      CLI exit
=====================  ========================================  ============
``RefusedError``       the server answered with an error          1
                       (INVALID_ARGUMENT, NOT_FOUND, ...)
``UsageError``         a bad argument or config file; nothing     2
                       was sent
``UnreachableError``   no server there, or it did not answer      3
                       in time (UNAVAILABLE, DEADLINE_EXCEEDED)
``AuthError``          UNAUTHENTICATED or PERMISSION_DENIED        4
=====================  ========================================  ============

All derive from ``GranlabError``. ``err.message`` is the server's own
message (for a refused sweep it names the field, e.g. ``"spec.mu[1] = -1:
..."``), ``err.code`` the gRPC status code (``None`` for a ``UsageError``),
``err.field`` the field the message starts with, if any.
"""

from __future__ import annotations

import re

__all__ = ["GranlabError", "UsageError", "RefusedError", "AuthError", "UnreachableError"]

_FIELD = re.compile(r"^([A-Za-z_][\w.]*(?:\[\d+\])?(?:\.[\w]+)*) = ")


class GranlabError(Exception):
    """Base class of every error the granlab client raises."""

    def __init__(self, message: str, *, code=None, server: str | None = None, text: str | None = None):
        self.message = message
        self.code = code
        self.server = server
        m = _FIELD.match(message or "")
        self.field = m.group(1) if m else None
        super().__init__(text if text is not None else message)


class UsageError(GranlabError, ValueError):
    """A bad argument or configuration, found before anything was sent."""


class RefusedError(GranlabError):
    """The server refused the request; ``message`` is its reason (naming the field)."""


class AuthError(GranlabError, PermissionError):
    """Not authenticated (no or a bad token) or not permitted (another user's sweep)."""


class UnreachableError(GranlabError, ConnectionError):
    """The server cannot be reached or did not answer within the deadline."""


def from_rpc_error(err, server: str, tls: bool = False) -> GranlabError:
    """The exception for a failed call (a ``grpc.RpcError``), with the CLI's wording."""
    import grpc

    code = err.code() if hasattr(err, "code") else grpc.StatusCode.UNKNOWN
    message = (err.details() if hasattr(err, "details") else str(err)) or ""
    C = grpc.StatusCode
    if code == C.UNAVAILABLE:
        hint = "Is granlab-server running there? Choose another with server=, GRANLAB_SERVER or the config file."
        if "certificate verify failed" in message:
            hint = ("The server's certificate is not trusted: give the CA that signed it with ca_cert= "
                    '(or "ca_cert" in ~/.config/granlab/config.json).')
        elif tls and ("WRONG_VERSION_NUMBER" in message or "andshake" in message):
            hint = "The TLS handshake failed; if the server runs without TLS, drop tls= / ca_cert=."
        elif not tls and ("Socket closed" in message or "Connection reset" in message):
            hint = "The server closed the connection; if it uses TLS, pass tls=True (and ca_cert=)."
        text = f"cannot reach the granlab server at {server} ({message})\n  {hint}"
        return UnreachableError(message, code=code, server=server, text=text)
    if code == C.DEADLINE_EXCEEDED:
        text = f"the granlab server at {server} did not answer in time ({message})"
        return UnreachableError(message, code=code, server=server, text=text)
    if code == C.UNAUTHENTICATED:
        text = (f"not authenticated by the server at {server}: {message}\n  Give a valid token with token=, "
                'GRANLAB_TOKEN or "token" in ~/.config/granlab/config.json '
                "(an admin creates one with: granlab-server token add NAME).")
        return AuthError(message, code=code, server=server, text=text)
    if code == C.PERMISSION_DENIED:
        return AuthError(message, code=code, server=server, text=f"permission denied: {message}")
    if code == C.INVALID_ARGUMENT:
        return RefusedError(message, code=code, server=server, text=f"rejected by the server: {message}")
    if code == C.NOT_FOUND:
        return RefusedError(message, code=code, server=server, text=message or "not found")
    if code == C.UNIMPLEMENTED:
        text = (f"the server at {server} does not support this request ({message}); "
                "it may be an older version")
        return RefusedError(message, code=code, server=server, text=text)
    return RefusedError(message, code=code, server=server, text=f"server error ({code.name}): {message}")
