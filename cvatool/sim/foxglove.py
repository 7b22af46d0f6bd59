"""Foxglove messages of one simulator step, as JSON-able dicts (no I/O here).

Each builder returns a message of one of Foxglove's own schemas (the npm
package ``@foxglove/schemas``, version :data:`SCHEMAS_VERSION`, whose JSON
Schemas ship in ``foxglove_schemas/`` under its MIT licence); an MCAP writer
puts each on its channel with schema encoding ``jsonschema``, message encoding
``json`` and the schema name of :data:`TOPICS`.

Topics and frames
-----------------
========================  ===========================  ===================================
topic                     schema                       content
========================  ===========================  ===================================
``/camera/calibration``   foxglove.CameraCalibration   the learner's camera (:func:`calibration`)
``/camera/annotations``   foxglove.ImageAnnotations    each agent's feature points and outline
``/camera/image``         foxglove.CompressedImage     the rendered camera view, PNG (or RawImage)
``/top/image``            foxglove.CompressedImage     the rendered top view, PNG
``/scene``                foxglove.SceneUpdate         field, walls, goal, line, ball, robots
``/tf``                   foxglove.FrameTransforms     the frames below, as they move
``/tf_static``            foxglove.FrameTransforms     the camera's mount on the learner
========================  ===========================  ===================================

The poses are the ``/tf`` frames; a log's ``/truth/<object>`` topics are its
contract's (the ``truth.*`` numbers, schema ``cvatool.Truth.<object>``, written
by the MCAP writer), which a Plot panel graphs (``/truth/ball.vx``).

Frames: ``world`` (the field's frame of :mod:`cvatool.sim.settings`: origin at
the centre, x towards the goal, z up), ``learner`` and ``agent`` (each robot's
body: x ahead, y left, z up, on the floor below its centre), ``ball`` (at its
centre, axes as ``world``'s) and ``learner_camera`` (the optical frame Foxglove
expects: z along the optical axis, x right, y down in the image); ``/tf`` holds
world -> learner, world -> agent and world -> ball, ``/tf_static`` learner ->
learner_camera.  The
calibration's ``K`` follows ROS's and OpenCV's convention (integer coordinates
at pixel centres), so its principal point is the camera model's ``(W/2, H/2)``
minus half a pixel; annotations use Foxglove's convention (origin at the image's
top-left corner), the camera model's, so a feature's pixel coordinates are used
as they are.

Every message of one step carries the step's timestamp; Foxglove's Image panel
matches annotations to images by it.  Motion goes through ``/tf`` only, so the
calibration, the scene and the camera's mount are constant: :func:`episode_messages` are written at
each episode's first step, :func:`step_messages` at every step.  Messages may
share their constant parts (the field's cubes): treat them as read-only.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping
from functools import cache
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._foxglove_annotations import ANNOTATION_COLOURS as ANNOTATION_COLOURS
from ._foxglove_annotations import EXTRA_COLOURS as EXTRA_COLOURS
from ._foxglove_annotations import image_annotations as image_annotations
from ._foxglove_scene import AGENT as AGENT
from ._foxglove_scene import BALL as BALL
from ._foxglove_scene import CAMERA as CAMERA
from ._foxglove_scene import LEARNER as LEARNER
from ._foxglove_scene import WORLD as WORLD
from ._foxglove_scene import Message as Message
from ._foxglove_scene import calibration as calibration
from ._foxglove_scene import camera_in_body as camera_in_body
from ._foxglove_scene import camera_mount as camera_mount
from ._foxglove_scene import scene as scene
from ._foxglove_scene import stamp as stamp
from ._foxglove_scene import transforms as transforms
from ._png import png as png
from ._png import png_indexed as png_indexed
from .render import Snapshot
from .settings import Settings

SCHEMAS_VERSION = "2.1.0"
"""The ``@foxglove/schemas`` release the shipped JSON Schemas come from."""
TOPICS: dict[str, str] = {
    "/camera/calibration": "foxglove.CameraCalibration",
    "/camera/annotations": "foxglove.ImageAnnotations",
    "/camera/image": "foxglove.CompressedImage",
    "/scene": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/tf_static": "foxglove.FrameTransforms",
    "/top/image": "foxglove.CompressedImage",
}
"""Schema name of each topic (``/camera/image`` is foxglove.RawImage with ``png=False``)."""
TOP_VIEW = "top_view"
"""Frame id of the top view's image (a picture of ``world`` from above, not a camera)."""


@cache
def schema(name: str) -> dict[str, Any]:
    """The JSON Schema of a Foxglove schema name (``"foxglove.SceneUpdate"``).

    Raises
    ------
    KeyError
        For a schema that is not shipped.
    """
    return json.loads(schema_bytes(name))  # type: ignore[no-any-return]


@cache
def schema_bytes(name: str) -> bytes:
    """The shipped JSON Schema file of ``name``, as bytes (an MCAP Schema record's data)."""
    folder = resources.files("cvatool.sim") / "foxglove_schemas"
    path = folder / f"{name}.json"
    if not path.is_file():
        shipped = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))
        raise KeyError(f"no shipped Foxglove schema {name!r}; shipped: {', '.join(shipped)}")
    return path.read_bytes()


def image(
    rgb: NDArray[np.uint8], t_ns: int, *, compressed: bool = True, frame_id: str = CAMERA
) -> Message:
    """An image: foxglove.CompressedImage (PNG) or, with ``compressed=False``, RawImage.

    Bytes are base64 text, as Foxglove's JSON encoding of ``bytes`` fields expects.
    """
    if compressed:
        return compressed_image(png(rgb), t_ns, frame_id)
    h, w = rgb.shape[:2]
    return {
        "timestamp": stamp(t_ns),
        "frame_id": frame_id,
        "width": int(w),
        "height": int(h),
        "encoding": "rgb8",
        "step": int(3 * w),
        "data": base64.b64encode(np.ascontiguousarray(rgb).tobytes()).decode("ascii"),
    }


def compressed_image(
    data: bytes, t_ns: int, frame_id: str = CAMERA, image_format: str = "png"
) -> Message:
    """foxglove.CompressedImage of an encoded picture (``data``, e.g. :func:`png_indexed`'s)."""
    return {
        "timestamp": stamp(t_ns),
        "frame_id": frame_id,
        "data": base64.b64encode(data).decode("ascii"),
        "format": image_format,
    }


def episode_messages(settings: Settings, t_ns: int, agent: bool = True) -> dict[str, Message]:
    """The constant topics, for each episode's first step: calibration, scene, camera mount."""
    return {
        "/camera/calibration": calibration(settings, t_ns),
        "/scene": scene(settings, t_ns, agent=agent),
        "/tf_static": camera_mount(settings, t_ns),
    }


def step_messages(
    snap: Snapshot,
    features: Mapping[str, float],
    t_ns: int,
    settings: Settings,
    rgb: NDArray[np.uint8] | None = None,
) -> dict[str, Message]:
    """The topics that change at every step (``/camera/image`` only when ``rgb`` is given).

    Returns
    -------
    dict of topic to message
        ``/tf``, ``/camera/annotations`` and maybe ``/camera/image``.
    """
    out: dict[str, Message] = {
        "/camera/annotations": image_annotations(features, t_ns),
        "/tf": transforms(snap, settings, t_ns),
    }
    if rgb is not None:
        out["/camera/image"] = image(rgb, t_ns)
    return out
