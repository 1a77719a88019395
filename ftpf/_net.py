"""Where ftpf's servers listen (the meshcat viewer, a local Dask cluster's dashboard): the
check of a listening address given on the command line, and the warning said when one is
reachable from the network. Every server listens on :data:`LOOPBACK` unless an option names
another address."""

from __future__ import annotations

import ipaddress
import re
import socket
import sys

from .errors import CampaignError

#: Where every server ftpf starts listens unless an option says otherwise: this machine only.
LOOPBACK = "127.0.0.1"

HOST_HINT = ("give an address of this machine: 127.0.0.1 (the default: this machine only), ::1, localhost, "
              "one of its network addresses, or 0.0.0.0 (every interface)")


def listen_host(text: str, option: str, error) -> tuple[str, bool]:
    """(host, loopback) of a server's listening address given as ``option``: an IP address or a
    host name of this machine, one a socket can be bound to (else ``error``, an FtpfError class,
    with a hint); ``loopback`` is True when every address it stands for is a loopback one."""
    host = text.strip()
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not re.fullmatch(r"[A-Za-z0-9_.:%-]+", host):
        raise error(f"{text!r} is not an IP address or a host name", where=option, hint=HOST_HINT)
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as exc:
        raise error(f"{text!r} is not an address of this machine ({exc})", where=option, hint=HOST_HINT) from None
    usable, why = [], ""
    for family, _, _, _, sockaddr in infos:
        try:  # a trial bind on a free port: the server's own bind would fail the same way
            with socket.socket(family, socket.SOCK_STREAM) as s:
                s.bind((sockaddr[0], 0, *sockaddr[2:]))
            usable.append(sockaddr[0])
        except OSError as exc:
            why = exc.strerror or str(exc)
    if not usable:
        raise error(f"cannot listen on {text!r} ({why})", where=option, hint=HOST_HINT)
    return host, all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in usable)


def warn_reachable(server: str, address: str) -> None:
    """The one line said when a server listens on an address other than a loopback one."""
    print(f"warning: {server} is reachable from the network at {address}, not only from this machine",
          file=sys.stderr, flush=True)


def dashboard_address(text: str) -> tuple[str, bool]:
    """(HOST:PORT for Dask, loopback) of ``--dashboard-address``: HOST:PORT, HOST (a free port),
    PORT or :PORT (on 127.0.0.1: unlike Dask, where a missing host means every interface)."""

    text = text.strip()
    if text.isdigit():
        host, port = LOOPBACK, text
    elif text.count(":") == 1:
        host, port = text.split(":")
        host = host or LOOPBACK
    elif ":" not in text:
        host, port = text, "0"
    else:
        raise CampaignError(f"{text!r} is not HOST:PORT (Dask's dashboard takes an IPv4 address or a host name)",
                            where="--dashboard-address", hint="e.g. --dashboard-address 127.0.0.1:8787")
    if not (port.isdigit() and int(port) <= 65535):
        raise CampaignError(f"port {port!r} of {text!r} is not a number from 0 to 65535", where="--dashboard-address",
                            hint="e.g. --dashboard-address 127.0.0.1:8787 (port 0: a free one)")
    host, loopback = listen_host(host, "--dashboard-address", CampaignError)
    return f"{host}:{int(port)}", loopback
