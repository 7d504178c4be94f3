"""Security of the link: loopback-only binding, CurveZMQ keys and the socket options both sides
share.

A robot side binds; by default only to a loopback address (``tcp://127.0.0.1:PORT``,
``tcp://[::1]:PORT``, ``tcp://localhost:PORT``) or a local transport (``ipc://``,
``inproc://``). Anything else needs ``allow_remote=True`` (``--allow-remote`` on the command
line). With CurveZMQ (``--curve DIR``) the link is encrypted, the controller checks the robot
side's public key, and the robot side lets through only controllers whose public key is in
``DIR/authorized/``; a peer without such a key completes no handshake, so nothing it sends
reaches the bridge and nothing is sent to it.

The key directory made by :func:`generate_keys` (``tribots keys generate DIR``)::

    DIR/server.key             robot side's public key (the controller needs it)
    DIR/server.key_secret      robot side's secret key (only the robot needs it)
    DIR/controller.key         controller's public key
    DIR/controller.key_secret  controller's secret key (only the controller needs it)
    DIR/authorized/controller.key   public keys the robot side accepts (one file each)

The files are in the ZeroMQ certificate format (``zmq_cert``, readable by czmq and by
``zmq.auth.load_certificate``).
"""

import ipaddress
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import zmq
import zmq.auth

from drivers.protocol import TRANSPORT_MAX_BYTES

SERVER = "server"
CONTROLLER = "controller"
AUTHORIZED = "authorized"


class KeyFileError(ValueError):
    """A key directory that is missing, incomplete or unreadable."""


def is_loopback(endpoint: str) -> bool:
    """True if binding ``endpoint`` exposes nothing beyond this machine."""
    if endpoint.startswith(("ipc://", "inproc://")):
        return True
    if not endpoint.startswith("tcp://"):
        return False
    rest = endpoint[len("tcp://") :]
    if ";" in rest:
        return False
    host, sep, _port = rest.rpartition(":")
    if not sep:
        return False
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # "*", an interface name or a host name


PORT_MIN, PORT_MAX = 1, 65535
"""The TCP ports an endpoint may name (libzmq takes a larger number modulo 65536)."""


def _check_form(endpoint: str, wildcard_port: bool) -> None:
    """``ValueError`` unless ``endpoint`` is tcp://HOST:PORT (PORT a decimal number in
    range, or ``*`` where ``wildcard_port``), ipc://PATH or inproc://NAME."""
    if not endpoint.startswith(("tcp://", "ipc://", "inproc://")):
        raise ValueError(f"endpoint {endpoint!r} must be tcp://HOST:PORT, ipc://PATH or inproc://")
    if not endpoint.startswith("tcp://"):
        return
    host, sep, port = endpoint[len("tcp://") :].rpartition(":")
    if not sep or not host:
        raise ValueError(f"endpoint {endpoint!r} has no port: tcp://HOST:PORT")
    if port == "*" and wildcard_port:
        return
    if not (port.isascii() and port.isdigit() and PORT_MIN <= int(port) <= PORT_MAX):
        raise ValueError(
            f"endpoint {endpoint!r}: the port must be a number from {PORT_MIN} to {PORT_MAX}"
            + (" (or * for any free one)" if wildcard_port else "")
            + f", got {port!r}"
        )


def check_connect_endpoint(endpoint: str) -> str:
    """``endpoint`` if a controller may connect to it; ``ValueError`` saying why not."""
    _check_form(endpoint, wildcard_port=False)
    return endpoint


def check_bind_endpoint(endpoint: str, allow_remote: bool = False) -> str:
    """``endpoint`` if it may be bound; ``ValueError`` saying why not otherwise."""
    _check_form(endpoint, wildcard_port=True)
    if not allow_remote and not is_loopback(endpoint):
        raise ValueError(
            f"endpoint {endpoint!r} is not a loopback address; binding it would expose the "
            "robot to the network: use tcp://127.0.0.1:PORT, or pass --allow-remote (and "
            "--curve where the command has it)"
        )
    return endpoint


def configure(sock: zmq.Socket, hwm: int = 16) -> None:
    """Options every socket of the link has (both sides).

    No lingering at close, a transport limit on message size, small queues (the link never
    wants a backlog), fast reconnects and ZMTP heartbeats that drop a dead TCP connection.
    """
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.MAXMSGSIZE, TRANSPORT_MAX_BYTES)
    sock.setsockopt(zmq.SNDHWM, hwm)
    sock.setsockopt(zmq.RCVHWM, hwm)
    sock.setsockopt(zmq.RECONNECT_IVL, 50)
    sock.setsockopt(zmq.RECONNECT_IVL_MAX, 500)
    sock.setsockopt(zmq.HEARTBEAT_IVL, 100)
    sock.setsockopt(zmq.HEARTBEAT_TIMEOUT, 300)
    sock.setsockopt(zmq.HEARTBEAT_TTL, 300)


# ----------------------------------------------------------------------------- keys


def generate_keys(directory: str | os.PathLike, force: bool = False) -> dict[str, str]:
    """Make a robot-side and a controller key pair in ``directory``; authorise the controller.

    Refuses to overwrite existing keys unless ``force``. Returns the paths written.
    """
    if not zmq.has("curve"):
        raise KeyFileError("this libzmq was built without CurveZMQ")
    d = Path(directory)
    existing = [p for p in (d / f"{SERVER}.key", d / f"{CONTROLLER}.key") if p.exists()]
    if existing and not force:
        raise KeyFileError(f"{existing[0]} exists; pass --force to replace the keys")
    d.mkdir(parents=True, exist_ok=True)
    auth = d / AUTHORIZED
    auth.mkdir(exist_ok=True)
    out: dict[str, str] = {}
    for name in (SERVER, CONTROLLER):
        for suffix in (".key", ".key_secret"):
            p = d / f"{name}{suffix}"
            if p.exists():
                p.unlink()
        public, secret = zmq.auth.create_certificates(str(d), name)
        os.chmod(secret, 0o600)
        out[f"{name}_public"] = public
        out[f"{name}_secret"] = secret
    allowed = auth / f"{CONTROLLER}.key"
    shutil.copyfile(out[f"{CONTROLLER}_public"], allowed)
    out["authorized"] = str(auth)
    return out


def _load(path: Path, secret: bool) -> tuple[bytes, bytes | None]:
    if not path.is_file():
        raise KeyFileError(f"key file {path} not found (make keys: `tribots keys generate DIR`)")
    try:
        public, sec = zmq.auth.load_certificate(str(path))
    except Exception as e:  # noqa: BLE001 - any unreadable key file is a user error
        raise KeyFileError(f"cannot read key file {path}: {e}") from None
    if secret and not sec:
        raise KeyFileError(f"key file {path} holds no secret key")
    return public, sec


@dataclass(frozen=True)
class ServerKeys:
    """What the robot side needs: its own key pair and the directory of allowed controllers."""

    public: bytes
    secret: bytes
    authorized: Path


@dataclass(frozen=True)
class ClientKeys:
    """What the controller needs: its own key pair and the robot side's public key."""

    public: bytes
    secret: bytes
    server_public: bytes


def load_server_keys(directory: str | os.PathLike) -> ServerKeys:
    d = Path(directory)
    public, secret = _load(d / f"{SERVER}.key_secret", secret=True)
    auth = d / AUTHORIZED
    if not auth.is_dir() or not any(auth.glob("*.key")):
        raise KeyFileError(f"{auth} holds no public keys of allowed controllers")
    assert secret is not None
    return ServerKeys(public, secret, auth)


def load_client_keys(directory: str | os.PathLike, name: str = CONTROLLER) -> ClientKeys:
    d = Path(directory)
    public, secret = _load(d / f"{name}.key_secret", secret=True)
    server_public, _ = _load(d / f"{SERVER}.key", secret=False)
    assert secret is not None
    return ClientKeys(public, secret, server_public)


def apply_server_keys(sock: zmq.Socket, keys: ServerKeys) -> None:
    sock.curve_secretkey = keys.secret
    sock.curve_publickey = keys.public
    sock.curve_server = True


def apply_client_keys(sock: zmq.Socket, keys: ClientKeys) -> None:
    sock.curve_secretkey = keys.secret
    sock.curve_publickey = keys.public
    sock.curve_serverkey = keys.server_public


def start_authenticator(ctx: zmq.Context, keys: ServerKeys):
    """Start the ZAP handler that admits only the controllers in ``keys.authorized``.

    Must run before the socket binds; stop it with ``.stop()`` after closing the socket.
    """
    from zmq.auth.thread import ThreadAuthenticator

    auth = ThreadAuthenticator(ctx)
    auth.start()
    auth.configure_curve(domain="*", location=str(keys.authorized))
    return auth
