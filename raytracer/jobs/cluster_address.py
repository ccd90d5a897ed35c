"""A Dask scheduler's address, checked before Dask is given it: its form, then a bounded handshake.

``--scheduler ADDRESS`` names a running scheduler. Dask's client, given an
address that is wrong in some way, may wait without end (a server that accepts
connections and never answers), allocate what a garbage length prefix asks for
(an HTTP server's reply read as a message size), or print pages of text (an
``inproc://`` address, a port out of range). So, before the client is made:

1. :func:`parse_address` takes ``tcp://HOST:PORT``, ``HOST:PORT``, ``tls://HOST:PORT``
   (the port 8786 when none is given) and refuses any other form, or a port
   outside 1..65535, at once and in one line;
2. :func:`probe` (for ``tcp``) connects, sends a handshake as Dask's client does
   and reads the scheduler's, all within the connection's time budget
   (:data:`raytracer.jobs.cluster.CONNECT_TIMEOUT`, 10 s): a refused connection is
   tried again until then (a scheduler may be starting), silence is "did not
   answer within", and anything but a Dask handshake (checked by its framing
   and its content, never by allocating what it claims) is "not a Dask
   scheduler".

A ``tls`` address is not probed (its handshake needs the certificates that only
Dask's client is given); Dask's own timeout bounds it.

Dask's framing over TCP, as read here: an 8-byte little-endian total size; then
the count of frames (8 bytes), each frame's size (8 bytes each) and the frames;
the handshake is one msgpack map with ``compression``, ``python`` and
``pickle-protocol``.
"""

from __future__ import annotations

import re
import socket
import struct
import sys
import time
from dataclasses import dataclass

__all__ = ["DEFAULT_PORT", "Address", "parse_address", "probe"]

DEFAULT_PORT = 8786
# A handshake is tens of bytes; anything claiming more is not one.
_MOST_HANDSHAKE = 64 * 2**10
_ADDRESS = re.compile(
    r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[^:/\[\]\s]+)"
    r"(?::(?P<port>[^/]*))?/?"
)


class ClusterError(RuntimeError):
    """Rendering on a Dask cluster cannot start or go on (the message says why and what to do)."""


class AddressError(ValueError):
    """An address that is not one of a Dask scheduler (the message says why)."""


@dataclass(frozen=True)
class Address:
    """A scheduler's address: ``scheme://host:port``.

    Examples
    --------
    >>> parse_address("127.0.0.1").url
    'tcp://127.0.0.1:8786'
    """

    scheme: str
    host: str
    port: int

    @property
    def url(self) -> str:
        """The address as Dask takes it."""
        return f"{self.scheme}://{self.host}:{self.port}"


def _shown(text: str) -> str:
    return text if len(text) <= 80 else text[:80] + "..."


def parse_address(text: str) -> Address:
    """The scheduler address ``text``, or an :class:`AddressError` saying what is wrong.

    Examples
    --------
    >>> parse_address("tcp://[::1]:9000")
    Address(scheme='tcp', host='[::1]', port=9000)
    >>> parse_address("inproc://192.168.1.2/1/2")
    Traceback (most recent call last):
    ...
    raytracer.jobs.cluster_address.AddressError: cannot use the Dask scheduler address \
'inproc://192.168.1.2/1/2': 'inproc' is not a network address; give tcp://HOST:PORT \
(or tls://HOST:PORT) of a running scheduler, or 'local'
    """
    hint = "give tcp://HOST:PORT (or tls://HOST:PORT) of a running scheduler, or 'local'"
    start = f"cannot use the Dask scheduler address '{_shown(text)}'"
    match = _ADDRESS.fullmatch(text.strip())
    scheme = (match["scheme"] if match else None) or (
        text.split("://", 1)[0] if "://" in text else "tcp"
    )
    if scheme.lower() not in ("tcp", "tls"):
        raise AddressError(f"{start}: '{_shown(scheme)}' is not a network address; {hint}")
    if not match:
        raise AddressError(f"{start}: it is not of the form HOST:PORT; {hint}")
    port_text = match["port"]
    if port_text is None or port_text == "":
        port = DEFAULT_PORT
    elif not re.fullmatch(r"\d{1,5}", port_text) or not 1 <= int(port_text) <= 65535:
        raise AddressError(f"{start}: the port must be a number from 1 to 65535; {hint}")
    else:
        port = int(port_text)
    return Address(scheme.lower(), match["host"], port)


def _handshake() -> bytes:
    """A client's handshake, framed as Dask frames it over TCP."""
    import msgpack

    info = {
        "compression": None,
        "python": tuple(sys.version_info)[:3],
        "pickle-protocol": 5,
    }
    frame = msgpack.packb(info, use_bin_type=True)
    body = struct.pack("<QQ", 1, len(frame)) + frame
    return struct.pack("<Q", len(body)) + body


def _read(sock: socket.socket, n: int, deadline: float) -> bytes:
    """``n`` bytes, or fewer if the peer closes; ``TimeoutError`` at the deadline."""
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(n - len(data))
        if not chunk:
            break
        data += chunk
    return data


def _is_handshake(body: bytes) -> bool:
    """Whether ``body`` (after the size) is one msgpack map of a Dask handshake."""
    import msgpack

    if len(body) < 16:
        return False
    (count,) = struct.unpack("<Q", body[:8])
    if not 1 <= count <= 16 or len(body) < 8 + 8 * count:
        return False
    sizes = struct.unpack(f"<{count}Q", body[8 : 8 + 8 * count])
    if sum(sizes) != len(body) - 8 - 8 * count:
        return False
    try:
        info = msgpack.unpackb(body[8 + 8 * count : 8 + 8 * count + sizes[0]], raw=False)
    except Exception:  # msgpack raises several kinds for what is not msgpack
        return False
    return isinstance(info, dict) and "pickle-protocol" in info


def probe(address: Address, timeout: float) -> None:
    """Check, within ``timeout`` seconds, that a Dask scheduler answers at ``address``.

    Raises
    ------
    raytracer.jobs.cluster.ClusterError
        Nothing listens there until the timeout, the name does not resolve, the
        server does not answer within the timeout, or it answers with something
        that is not a Dask handshake.
    """
    deadline = time.monotonic() + timeout
    host = address.host.strip("[]")
    advice = (
        "start one with 'dask scheduler' and workers with 'dask worker ADDRESS' (docs/cluster.md)"
    )
    while True:
        left = deadline - time.monotonic()
        try:
            sock = socket.create_connection((host, address.port), timeout=max(left, 0.01))
            break
        except socket.gaierror as error:
            raise ClusterError(
                f"cannot reach a Dask scheduler at {address.url}: the host name does not"
                f" resolve ({error.strerror or error}); {advice}"
            ) from None
        except OSError as error:  # refused (not started yet?), unreachable, timed out
            if time.monotonic() + 0.1 >= deadline:
                raise ClusterError(
                    f"cannot reach a Dask scheduler at {address.url} within {timeout:g} s "
                    f"({type(error).__name__}: {error.strerror or error}); {advice}"
                ) from None
            time.sleep(0.1)
    size, head, body = None, b"", b""
    with sock:
        try:
            sock.settimeout(max(deadline - time.monotonic(), 0.01))
            sock.sendall(_handshake())
            head = _read(sock, 8, deadline)
            size = struct.unpack("<Q", head)[0] if len(head) == 8 else None
            body = b""
            if size is not None and 16 <= size <= _MOST_HANDSHAKE:
                body = _read(sock, size, deadline)
        except TimeoutError:
            raise ClusterError(
                f"the server at {address.url} accepted the connection but did not answer as a"
                f" Dask scheduler within {timeout:g} s: is it a Dask scheduler's address"
                f" (port {DEFAULT_PORT} by default)? {advice}"
            ) from None
        except OSError as error:  # reset or closed as soon as it read our handshake
            size, head = None, (error.strerror or type(error).__name__).encode()
        if size is None or len(body) != size or not _is_handshake(body):
            first = (head + body)[:16]
            raise ClusterError(
                f"{address.url} is not a Dask scheduler: it answered {first!r} instead of Dask's"
                f" handshake; give the address 'dask scheduler' prints (docs/cluster.md)"
            )
