"""ROS ``map_server`` maps: the YAML file and its image, read as map_server reads them.

The YAML names the image and how to read it::

    image: building.pgm          # relative to the YAML's folder, or absolute
    resolution: 0.05             # metres per pixel
    origin: [-10.0, -10.0, 0.0]  # the lower-left pixel's corner: x, y (metres), yaw (radians)
    negate: 0                    # 1: white is occupied
    occupied_thresh: 0.65
    free_thresh: 0.196
    mode: trinary                # optional: trinary (default), scale or raw

Each key but ``mode`` is required, as map_server requires it; a key map_server does not know is
an error here (a misspelt threshold must not pass unnoticed). Pixels become occupied, free or
unknown as ROS 1's map_server (``image_loader.cpp``) decides, for every image Pillow reads (PGM
and PNG above all; the thresholds are strict, as there):

- the pixel's shade ``avg`` is the mean of its colour channels (a grey image's one value), in
  ``trinary`` mode the alpha channel averaged in as a fourth channel when the image has one; with
  ``negate`` it is ``255 - avg``; its occupancy is ``p = (255 - avg) / 255``;
- ``trinary`` and ``scale``: occupied when ``p > occupied_thresh``, free when
  ``p < free_thresh``, else unknown (map_server's scaled values 1-99 of ``scale`` mode are a cost,
  and robosim has none: a cell is a wall or it is not);
- ``raw``: the shade itself is the occupancy in percent; 0-100 are thresholded as above
  (``p = avg / 100``), values above 100 (255 is ROS's -1) are unknown.

The unknown cells are returned apart (:class:`~robosim.world.maps.MapData`): the world decides
what they are (``map.unknown``, solid by default; docs/buildings.md). Errors are
:class:`~robosim.errors.MapError`, one message naming the file and the key.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from robosim.errors import MapError
from robosim.limits import LimitError, check_cell
from robosim.world.maps import MapData, load_image

__all__ = ["ROS_KEYS", "ROS_MODES", "ROS_SPECKLE_M2", "occupancy_classes", "read_ros_map"]

#: The keys of a map_server YAML, the required ones first.
ROS_KEYS: tuple[str, ...] = ("image", "resolution", "origin", "negate", "occupied_thresh",
                             "free_thresh", "mode")
_REQUIRED = ROS_KEYS[:-1]
ROS_MODES: tuple[str, ...] = ("trinary", "scale", "raw")
#: The default speckle area of a ROS map, m²: a SLAM map's lone pixels (a 5 cm map's blocks of
#: up to 3 pixels) go, a 10 cm post stays.
ROS_SPECKLE_M2 = 0.01


def _number(path: Path, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise MapError(f"{path}: {key}: expected a finite number, got {v!r}")
    return float(v)


def _load_yaml(path: Path) -> dict:
    from robosim.world.maps import _check_file  # a FIFO, a device, a huge file: refused

    _check_file(path, "map YAML")
    from robosim.world.loading import _Loader  # a SafeLoader that rejects duplicate keys

    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_Loader)
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise MapError(f"{path}: {where}invalid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: invalid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise MapError(f"{path}: expected a mapping of map_server keys ({', '.join(ROS_KEYS)}), "
                       f"got {type(data).__name__}")
    return data


def _confine_image(path: Path, name: str, image: Path) -> None:
    """Read for a world, the image must lie in the world's folder (or below), or, for a YAML
    the world was allowed to read outside it, in the YAML's own folder: a map from elsewhere
    must not make robosim read any image the user can (robosim.world.confine). A YAML read by
    itself (``read_ros_map``, the Python API) is the caller's own choice, as is a world dict's
    ``map.file``."""
    from robosim.world.confine import allowed_outside, current_root, outside, outside_message

    root = current_root()
    if root is None or allowed_outside():
        return
    what = "the world file's folder"
    if outside(path, root):
        root, what = path.parent, "the map YAML's folder"
    if outside(image, root):
        raise MapError(f"{path}: image: {outside_message(name, root, what)}")


def _check_keys(path: Path, data: dict) -> None:
    for key in data:
        if key not in ROS_KEYS:
            near = difflib.get_close_matches(str(key), ROS_KEYS, n=1)
            hint = (f"did you mean {near[0]!r}?" if near
                    else f"expected one of: {', '.join(ROS_KEYS)}")
            raise MapError(f"{path}: {key}: unknown map_server key; {hint}")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise MapError(f"{path}: {missing[0]}: required key missing (a map_server YAML has "
                       f"{', '.join(_REQUIRED)}, and optionally mode)")


def _read_image(path: Path, image: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """The image's colour channels ``(rows, cols, k)`` float (k = 1 grey or 3 colour, values
    0-255) and its alpha ``(rows, cols)`` float or ``None``."""
    im = load_image(image, where=f"{path}: image")
    with im:
        mode = im.mode
        if mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit PGM: to 8 bits, as SDL does
            arr = np.asarray(im, dtype=np.float64)
            top = 65535.0 if mode.startswith("I;16") or arr.max() > 255 else 255.0
            return (arr * (255.0 / top))[..., None], None
        if mode == "P":
            im = im.convert("RGBA" if "transparency" in im.info else "RGB")
        elif mode not in ("L", "LA", "RGB", "RGBA"):
            im = im.convert("RGBA" if "A" in mode else ("L" if mode in ("1", "F") else "RGB"))
        arr = np.asarray(im, dtype=np.float64)
    if arr.ndim == 2:
        return arr[..., None], None
    if arr.shape[2] in (2, 4):
        return arr[..., :-1], arr[..., -1]
    return arr, None


def occupancy_classes(colour: np.ndarray, alpha: np.ndarray | None, *, negate: bool,
                      occupied_thresh: float, free_thresh: float, mode: str,
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(occupied, unknown), each ``(rows, cols)`` bool, of an image's pixels as map_server
    classes them (see the module's docstring). ``colour (rows, cols, k)``: the colour channels,
    0-255 (k = 1 for grey, 3 for RGB); ``alpha (rows, cols)`` or ``None``: 0-255, 255 opaque."""
    if mode == "trinary" and alpha is not None:
        # map_server averages the alpha in as one more channel in trinary mode; a grey image
        # counts as three equal channels beside it (SDL and Magick read it as RGB).
        grey3 = colour.sum(axis=2) * (3.0 / colour.shape[2])
        avg = (grey3 + alpha) / 4.0
    else:
        avg = colour.mean(axis=2)
    if negate:
        avg = 255.0 - avg
    if mode == "raw":
        value = np.floor(avg)  # map_server stores the mean as an unsigned char
        known = value <= 100.0
        p = value / 100.0
    else:
        known = np.ones(avg.shape, dtype=bool)
        p = (255.0 - avg) / 255.0
    occupied = known & (p > occupied_thresh)
    free = known & (p < free_thresh) & ~occupied
    return occupied, ~(occupied | free)


def read_ros_map(path: str | Path) -> MapData:
    """Read a map_server map: the YAML at ``path`` and the image it names. Returns the occupied
    and unknown pixels (row 0 the image's top row), the map's ``resolution`` (metres per pixel),
    its ``origin`` (the lower-left corner, metres) and yaw (radians, about that corner).
    Raises :class:`~robosim.errors.MapError` naming the file and the key."""
    path = Path(path)
    data = _load_yaml(path)
    _check_keys(path, data)
    image = data["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapError(f"{path}: image: expected the image's file name, got {image!r}")
    resolution = _number(path, "resolution", data["resolution"])
    if resolution <= 0.0:
        raise MapError(f"{path}: resolution: must be > 0 (metres per pixel), got {resolution}")
    try:
        check_cell("resolution", resolution)
    except LimitError as exc:
        raise MapError(f"{path}: {exc}") from None
    origin = data["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"{path}: origin: expected [x, y, yaw] (metres, metres, radians), "
                       f"got {origin!r}")
    ox, oy, yaw = (_number(path, f"origin[{k}]", v) for k, v in enumerate(origin))
    negate = data["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{path}: negate: expected 0 or 1 (or false, true), got {negate!r}")
    occ_th = _number(path, "occupied_thresh", data["occupied_thresh"])
    free_th = _number(path, "free_thresh", data["free_thresh"])
    for key, v in (("occupied_thresh", occ_th), ("free_thresh", free_th)):
        if not 0.0 <= v <= 1.0:
            raise MapError(f"{path}: {key}: must lie in [0, 1], got {v}")
    if free_th > occ_th:
        raise MapError(f"{path}: free_thresh: must not exceed occupied_thresh ({occ_th}), "
                       f"got {free_th}")
    mode = data.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise MapError(f"{path}: mode: expected one of {', '.join(ROS_MODES)}, got {mode!r}")
    img = Path(image)
    img = img if img.is_absolute() else path.parent / img
    _confine_image(path, image, img)
    colour, alpha = _read_image(path, img)
    if colour.shape[0] == 0 or colour.shape[1] == 0:
        raise MapError(f"{path}: image: empty image ({colour.shape[1]} x {colour.shape[0]})")
    occupied, unknown = occupancy_classes(colour, alpha, negate=bool(negate),
                                          occupied_thresh=occ_th, free_thresh=free_th,
                                          mode=mode)
    return MapData(occupied, unknown if unknown.any() else None, cell_size_m=resolution,
                   origin_m=(ox, oy), yaw_rad=yaw, speckle_m2=ROS_SPECKLE_M2)
