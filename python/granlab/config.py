"""Where the client connects and with which credentials: the CLI's rules
(client/config.h), setting by setting the first of argument, environment,
config file, default:

=========  ===============  ==================  ===========  =====================
setting    argument         environment         config key   default
=========  ===============  ==================  ===========  =====================
server     ``server=``      ``GRANLAB_SERVER``  ``server``   ``127.0.0.1:50551``
token      ``token=``       ``GRANLAB_TOKEN``   ``token``    none (loopback admin)
ca_cert    ``ca_cert=``                         ``ca_cert``  system roots
tls        ``tls=True``                         ``tls``      off, on with a CA cert
=========  ===============  ==================  ===========  =====================

The config file is ``$XDG_CONFIG_HOME/granlab/config.json``, else
``~/.config/granlab/config.json``; a missing file is fine, a malformed one (or
an unknown key) is a ``UsageError`` naming the file. As with ``--tls``,
``tls`` can only switch TLS on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Mapping, Optional

from ._json import json_object
from .errors import UsageError

DEFAULT_SERVER = "127.0.0.1:50551"


@dataclass(frozen=True)
class Connection:
    server: str
    token: str = ""
    ca_cert_path: str = ""
    tls: bool = False
    timeout_s: float = 30.0
    server_source: str = "default"  # "server=", "GRANLAB_SERVER", the config path, "default"
    token_source: str = ""          # "" when there is no token

    def __repr__(self) -> str:  # never show the token
        return (f"Connection(server={self.server!r}, tls={self.tls}, token={'set' if self.token else 'none'}, "
                f"server_source={self.server_source!r}, token_source={self.token_source!r})")


def default_config_path(env: Mapping[str, str] = os.environ) -> str:
    x = env.get("XDG_CONFIG_HOME")
    if x:
        return os.path.join(x, "granlab", "config.json")
    h = env.get("HOME")
    if h:
        return os.path.join(h, ".config", "granlab", "config.json")
    return ""


def _read_config(path: str) -> dict:
    if not path:
        return {}
    try:
        with open(path, "rb") as f:
            text = f.read()
    except OSError:
        return {}  # a missing (or unreadable) file is no config, as in the CLI
    cfg = json_object(text, f"config file {path}", UsageError)
    for k, v in cfg.items():
        if k == "tls":
            if not isinstance(v, bool):
                raise UsageError(f'config file {path}: "tls" must be true or false')
        elif k in ("server", "token", "ca_cert"):
            if not isinstance(v, str):
                raise UsageError(f'config file {path}: "{k}" must be a string')
        else:
            raise UsageError(f'config file {path}: unknown key "{k}" (known: server, token, ca_cert, tls)')
    return cfg


def _first_set(arg, key, env, cfg, path, default):
    """(value, where it came from): the argument, else $GRANLAB_<KEY>, else the config file's key, else default."""
    var = "GRANLAB_" + key.upper()
    if arg:
        return str(arg), key + "="
    if env.get(var):
        return env[var], var
    if cfg.get(key):
        return cfg[key], path
    return default


def resolve_connection(server: Optional[str] = None, token: Optional[str] = None, tls: Optional[bool] = None,
                       ca_cert: Optional[str] = None, timeout: float = 30.0,
                       env: Mapping[str, str] = os.environ, config_path: Optional[str] = None,
                       insecure: bool = False) -> Connection:
    """The connection the CLI would use with these flags, environment and config file.
    Like the CLI, refuses (``UsageError``) to send a token without TLS to a server
    that is not on this machine unless ``insecure=True`` (``--insecure``)."""
    path = default_config_path(env) if config_path is None else config_path
    cfg = _read_config(path)
    try:
        timeout = float(timeout)
    except (TypeError, ValueError):
        raise UsageError(f"timeout: {timeout!r} is not a number of seconds") from None
    if not timeout > 0:
        raise UsageError("timeout: must be a positive number of seconds")

    srv, srv_src = _first_set(server, "server", env, cfg, path, (DEFAULT_SERVER, "default"))
    tok, tok_src = _first_set(token, "token", env, cfg, path, ("", ""))

    ca = str(ca_cert) if ca_cert else cfg.get("ca_cert", "")
    use_tls = bool(tls) or bool(ca) or bool(cfg.get("tls", False))
    if any(not (0x21 <= ord(ch) <= 0x7E) for ch in tok):
        raise UsageError(f"the token from {tok_src} contains a blank or non-printable character")
    if tok and not use_tls and not insecure and not is_loopback(srv):
        raise UsageError(f"refusing to send the token (from {tok_src}) in clear text to {srv}, which is not on "
                         "this machine: use tls=True (and ca_cert=), or insecure=True if the network is trusted")
    return Connection(server=srv, token=tok, ca_cert_path=ca, tls=use_tls, timeout_s=timeout,
                      server_source=srv_src, token_source=tok_src)


def is_loopback(addr: str) -> bool:
    """Whether a target address names this machine (common/address.cc)."""
    if addr.startswith(("unix:", "unix-abstract:")):
        return True
    host = addr
    for p in ("ipv4:", "ipv6:"):
        if host.startswith(p):
            host = host[len(p):]
    if host.startswith("["):
        host = host[1:host.find("]")]
    elif host.count(":") == 1:
        host = host[:host.rfind(":")]
    return host in ("localhost", "::1") or host.startswith("127.")
