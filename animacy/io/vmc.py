"""The VMC protocol (Virtual Motion Capture; OSC over UDP): the human pose as Unity humanoid bones.

VSeeFace, VirtualMotionCapture, EVMC4U (Unity), VMC4UE (Unreal) and VMC4B (Blender) receive
it ("Marionette" side, commonly on port 39539). Each frame is one OSC bundle (time tag
*immediately*) of the Marionette spec's messages (protocol.vmc.info, marionette spec v2.0):

* ``/VMC/Ext/Root/Pos "root" p.x p.y p.z q.x q.y q.z q.w``: the avatar's root object,
  kept at the origin with no rotation (the motion's translation is on ``Hips``);
* ``/VMC/Ext/Bone/Pos NAME p.x p.y p.z q.x q.y q.z q.w`` for each of the 19 bones of
  :data:`UNITY_BONES` (Unity ``HumanBodyBones`` names): the bone's local pose relative to
  its parent: ``Hips`` at the performer's pelvis, every other bone at its rest offset;
* ``/VMC/Ext/OK 1`` (a model is loaded, bones follow) and ``/VMC/Ext/T seconds``.

Rotations are local, relative to a T-pose rest in which every bone frame is aligned with
the world axes, which is how VRM's normalised humanoid bones are set up and how EVMC4U
and VSeeFace apply them (``localRotation``); a receiver's bones that are not sent
(``UpperChest``, ``LeftShoulder``, fingers) stay at rest. Coordinates are Unity's: left
handed, y up, metres, the avatar facing +z (its left at −x). animacy's human motion is
right handed with the performer facing +z and their left at +x, so the change of frame
is the mirror x → −x: positions ``(x, y, z) → (−x, y, z)``, rotations
``(x, y, z, w) → (x, −y, −z, w)`` (the conjugation of a rotation by the mirror). The
mirror is its own inverse.
"""
from __future__ import annotations

import errno
import ipaddress
import os
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from pythonosc import osc_bundle, osc_message
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message import OscMessage
from pythonosc.osc_message_builder import OscMessageBuilder

from animacy import human
from animacy.errors import InputError
from animacy.io.bone_names import UNITY
from animacy.skeleton import Skeleton

#: Schema joint → Unity ``HumanBodyBones`` name of the bone that starts at it.
UNITY_BONES: dict[str, str] = UNITY

#: The port VMC receivers (Marionettes) listen on by default.
DEFAULT_PORT = 39539

ROOT_ADDRESS = "/VMC/Ext/Root/Pos"
BONE_ADDRESS = "/VMC/Ext/Bone/Pos"
OK_ADDRESS = "/VMC/Ext/OK"
TIME_ADDRESS = "/VMC/Ext/T"

_MIRROR_POSITION = np.array([-1.0, 1.0, 1.0])
_MIRROR_ROTATION = np.array([1.0, -1.0, -1.0, 1.0])


def mirror_x(positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(..., 3)`` and rotations ``(..., 4)`` (x, y, z, w) between animacy's
    right-handed frame and Unity's left-handed one (either way: the mirror x → −x)."""
    return np.asarray(positions, float) * _MIRROR_POSITION, np.asarray(rotations, float) * _MIRROR_ROTATION


def parse_address(text: str, allow_remote: bool = False) -> tuple[str, int]:
    """``"HOST:PORT"`` (or ``":PORT"``, or ``"HOST"`` for :data:`DEFAULT_PORT`) → ``(ip, port)``.

    The host is resolved to an IPv4 address; one that is not loopback is refused unless
    ``allow_remote`` (the pose of the person in front of the camera would leave the
    machine). Raises InputError naming ``--vmc``.
    """
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = text, str(DEFAULT_PORT)
    host = host.strip("[] ") or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise InputError("--vmc", f"port {port_text!r} is not a number (expected HOST:PORT, e.g. 127.0.0.1:{DEFAULT_PORT})") from None
    if not 1 <= port <= 65535:
        raise InputError("--vmc", f"port {port} is out of range 1-65535")
    try:
        ip = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0]
    except (socket.gaierror, UnicodeError) as err:
        raise InputError("--vmc", f"cannot resolve host {host!r}: {err}") from None
    if not ipaddress.ip_address(ip).is_loopback and not allow_remote:
        named = host if host == ip else f"{host} ({ip})"
        raise InputError("--vmc", f"{named} is not a loopback address: the tracked pose would leave this "
                         "machine; add --vmc-allow-remote to send it there")
    return ip, port


def _message(address: str, *args) -> OscMessageBuilder:
    builder = OscMessageBuilder(address)
    for arg in args:
        builder.add_arg(arg)
    return builder


def encode_frame(skeleton: Skeleton | None, local_rotations: np.ndarray | None, root_position: np.ndarray | None,
                 seconds: float) -> bytes:
    """One frame as an OSC bundle datagram.

    Parameters
    ----------
    skeleton : Skeleton
        The schema skeleton (:data:`animacy.human.JOINTS` names, T-pose rest); None with no rotations.
    local_rotations : (19, 4) float or None
        Local rotations ``(x, y, z, w)`` relative to the rest (animacy's frame); None for
        a frame without a person: only ``OK`` and ``T`` are sent, receivers keep the last pose.
    root_position : (3,) float or None
        World position of the pelvis.
    seconds : float
        The sender's time (``/VMC/Ext/T``).
    """
    bundle = OscBundleBuilder(IMMEDIATELY)
    if local_rotations is not None:
        offsets = skeleton.offsets()
        offsets[skeleton.root] = root_position
        positions, quats = mirror_x(offsets, local_rotations)
        bundle.add_content(_message(ROOT_ADDRESS, "root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0).build())
        for j, name in enumerate(skeleton.names):
            bundle.add_content(_message(BONE_ADDRESS, UNITY_BONES[name], *positions[j].tolist(), *quats[j].tolist()).build())
    bundle.add_content(_message(OK_ADDRESS, 1).build())
    bundle.add_content(_message(TIME_ADDRESS, float(seconds)).build())
    return bundle.build().dgram


@dataclass
class VmcFrame:
    """One received VMC bundle, in Unity's frame.

    Attributes
    ----------
    bones : dict of str to (position (3,), rotation (4,))
        ``/VMC/Ext/Bone/Pos`` by bone name.
    root : (position (3,), rotation (4,)) or None
    ok : int or None
    time : float or None
    messages : int
        Messages in the bundle.
    received : float
        ``time.monotonic()`` when it arrived.
    """

    bones: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    root: tuple[np.ndarray, np.ndarray] | None = None
    ok: int | None = None
    time: float | None = None
    messages: int = 0
    received: float = 0.0


def decode_frame(dgram: bytes) -> VmcFrame:
    """Parse a VMC datagram (a bundle, possibly nested, or a single message).

    Raises ValueError (python-osc's parse errors) on a malformed datagram, or naming
    the message whose arguments are not those of the spec.
    """
    frame = VmcFrame(received=time.monotonic())

    def visit(item) -> None:
        if isinstance(item, OscBundle):
            for content in item:
                visit(content)
            return
        frame.messages += 1
        args = item.params
        if item.address in (BONE_ADDRESS, ROOT_ADDRESS):
            if len(args) < 8 or not isinstance(args[0], str) or not all(isinstance(a, float) for a in args[1:8]):
                raise ValueError(f"{item.address}: expected a name and 7 floats, got {args!r}")
            pose = (np.array(args[1:4]), np.array(args[4:8]))
            if item.address == ROOT_ADDRESS:
                frame.root = pose
            else:
                frame.bones[args[0]] = pose
        elif item.address == OK_ADDRESS:
            frame.ok = int(args[0])
        elif item.address == TIME_ADDRESS:
            frame.time = float(args[0])

    try:
        visit(OscBundle(dgram) if OscBundle.dgram_is_bundle(dgram) else OscMessage(dgram))
    except (osc_bundle.ParseError, osc_message.ParseError) as err:
        raise ValueError(f"not an OSC datagram: {err}") from None
    return frame


def pose_from_frame(frame: VmcFrame, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """The schema pose a received frame carries: local rotations ``(J, 4)`` and the root
    position ``(3,)``, back in animacy's frame (the inverse of :func:`encode_frame`).
    Raises ValueError naming a bone the frame lacks."""
    missing = [UNITY_BONES[n] for n in skeleton.names if UNITY_BONES[n] not in frame.bones]
    if missing:
        raise ValueError(f"the VMC frame has no {', '.join(missing)}")
    positions = np.array([frame.bones[UNITY_BONES[n]][0] for n in skeleton.names])
    quats = np.array([frame.bones[UNITY_BONES[n]][1] for n in skeleton.names])
    positions, quats = mirror_x(positions, quats)
    return quats / np.linalg.norm(quats, axis=-1, keepdims=True), positions[skeleton.root]


class VmcSender:
    """Sends frames to one VMC receiver over a connected UDP socket.

    Parameters
    ----------
    address : str
        ``HOST:PORT`` (see :func:`parse_address`).
    allow_remote : bool, default False
        Allow a host that is not loopback.

    The socket is connected so that the kernel reports a port nobody listens on
    (ICMP port unreachable): a first ``OK``/``T`` bundle is sent on construction and an
    unreachable port raises InputError then (and from :meth:`send` later on).
    """

    #: Seconds to wait for an ICMP port-unreachable answer to the first bundle.
    PROBE_SECONDS = 0.05

    def __init__(self, address: str, allow_remote: bool = False):
        self.host, self.port = parse_address(address, allow_remote)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.connect((self.host, self.port))
        self._start = time.monotonic()
        self.sent = 0  # frames sent, not counting the probe
        self._send(encode_frame(None, None, None, 0.0))
        time.sleep(self.PROBE_SECONDS)
        pending = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if pending:
            self.close()
            raise self._unreachable(OSError(pending, os.strerror(pending)))

    def _unreachable(self, err: OSError) -> InputError:
        if isinstance(err, ConnectionRefusedError) or err.errno == errno.ECONNREFUSED:
            return InputError("--vmc", f"nothing is listening on {self.host}:{self.port} (port unreachable); "
                              "start the VMC receiver first")
        return InputError("--vmc", f"cannot send to {self.host}:{self.port}: {err.strerror or err}")

    def send(self, skeleton: Skeleton | None, local_rotations: np.ndarray | None, root_position: np.ndarray | None) -> None:
        """Send one frame (arguments as :func:`encode_frame`; the time is the sender's clock)."""
        self._send(encode_frame(skeleton, local_rotations, root_position, time.monotonic() - self._start))
        self.sent += 1

    def _send(self, dgram: bytes) -> None:
        try:
            self._sock.send(dgram)
        except OSError as err:
            raise self._unreachable(err) from None

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "VmcSender":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class VmcReceiver:
    """A loopback VMC receiver that keeps every frame it gets (for tests and benchmarks).

    ``with VmcReceiver() as rx: ...`` listens on ``127.0.0.1:rx.port`` (a free port) in a
    background thread; :attr:`frames` fills with :class:`VmcFrame` s and :attr:`errors`
    with the problems of datagrams that did not parse.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0):
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        self._sock.bind((host, port))
        self._sock.settimeout(0.05)
        self.host, self.port = self._sock.getsockname()
        self.frames: list[VmcFrame] = []
        self.errors: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="animacy-vmc-receiver")

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                dgram = self._sock.recv(65536)
            except socket.timeout:
                continue
            try:
                self.frames.append(decode_frame(dgram))
            except ValueError as err:
                self.errors.append(str(err))

    def __enter__(self) -> "VmcReceiver":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        time.sleep(0.1)  # let the last datagrams in
        self._stop.set()
        self._thread.join()
        self._sock.close()


#: The Unity bones sent, in schema order.
SENT_BONES: list[str] = [UNITY_BONES[n] for n in human.JOINTS]
