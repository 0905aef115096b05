"""Camera images as drivers send them -> the H x W x 3 uint8 RGB array the tracker reads.

ROS-free: the fields of a ``sensor_msgs/Image`` (encoding, size, row ``step`` with its padding,
byte order) or of a ``sensor_msgs/CompressedImage`` (format, bytes). Encodings (ROS
``sensor_msgs/image_encodings`` names): ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``,
``mono16``, ``rgb16``, ``bgr16``, the four Bayer mosaics ``bayer_rggb8`` / ``bayer_bggr8`` /
``bayer_gbrg8`` / ``bayer_grbg8`` (debayered), ``yuv422`` (UYVY, as ROS names it) and
``yuv422_yuy2`` / ``yuyv`` (YUYV). 16-bit images are scaled to 8 bits by the frame's own
maximum (a 12-bit sensor's 0..4095 would otherwise be nearly black after ``>> 8``). Every
malformed image is a ValueError naming its cause, never a crash.
"""

from __future__ import annotations

import numpy as np

#: encoding -> (channels, bytes per channel)
_LAYOUT = {
    "rgb8": (3, 1),
    "bgr8": (3, 1),
    "rgba8": (4, 1),
    "bgra8": (4, 1),
    "mono8": (1, 1),
    "mono16": (1, 2),
    "rgb16": (3, 2),
    "bgr16": (3, 2),
    "bayer_rggb8": (1, 1),
    "bayer_bggr8": (1, 1),
    "bayer_gbrg8": (1, 1),
    "bayer_grbg8": (1, 1),
    "yuv422": (2, 1),
    "yuv422_yuy2": (2, 1),
    "yuyv": (2, 1),
}
ENCODINGS = tuple(_LAYOUT)
#: ROS Bayer pattern -> OpenCV's code (OpenCV names a mosaic by its second row's 2nd and 3rd
#: pixels: ROS's rggb is OpenCV's BG)
_BAYER = {
    "bayer_rggb8": "COLOR_BayerBG2RGB",
    "bayer_bggr8": "COLOR_BayerRG2RGB",
    "bayer_gbrg8": "COLOR_BayerGR2RGB",
    "bayer_grbg8": "COLOR_BayerGB2RGB",
}
_YUV = {
    "yuv422": "COLOR_YUV2RGB_UYVY",
    "yuv422_yuy2": "COLOR_YUV2RGB_YUYV",
    "yuyv": "COLOR_YUV2RGB_YUYV",
}


def decode_raw(
    encoding: str,
    width: int,
    height: int,
    step: int,
    data: bytes,
    bigendian: bool = False,
    max_pixels: int | None = None,
) -> np.ndarray:
    """RGB uint8 (H x W x 3) of a raw image: ``step`` bytes a row (padding beyond ``width``
    pixels ignored), ``bigendian`` for 16-bit data. ValueError on an unknown encoding, an empty
    image, one over ``max_pixels`` or data too short for its size."""
    import cv2

    layout = _LAYOUT.get(encoding)
    if layout is None:
        raise ValueError(
            f"unsupported image encoding '{encoding}' (known: {', '.join(ENCODINGS)})"
        )
    if width < 1 or height < 1:
        raise ValueError(f"empty image ({width}x{height})")
    if max_pixels is not None and width * height > max_pixels:
        raise ValueError(f"image {width}x{height} larger than max_image_pixels ({max_pixels})")
    ch, nbytes = layout
    row = width * ch * nbytes
    if step < row or len(data) < step * (height - 1) + row:
        raise ValueError(
            f"image data ({len(data)} B, step {step}) too short for {width}x{height} {encoding}"
        )
    if encoding in ("yuv422", "yuv422_yuy2", "yuyv") and width % 2:
        raise ValueError(f"{encoding} image of odd width {width}")
    buf = np.frombuffer(data if isinstance(data, (bytes, memoryview)) else bytes(data), np.uint8)
    rows = np.lib.stride_tricks.as_strided(buf, (height, row), (step, 1))
    if nbytes == 2:
        a = rows.copy().view(">u2" if bigendian else "<u2").reshape(height, width, ch)
        top = int(a.max())
        a = (a.astype(np.float32) * (255.0 / top) if top else a).astype(np.uint8)
    else:
        a = rows.reshape(height, width, ch)
    if encoding in _BAYER:
        return cv2.cvtColor(np.ascontiguousarray(a[:, :, 0]), getattr(cv2, _BAYER[encoding]))
    if encoding in _YUV:
        return cv2.cvtColor(np.ascontiguousarray(a), getattr(cv2, _YUV[encoding]))
    # OpenCV's conversions, not numpy's strided copies: a 640 x 480 RGBA -> RGB took numpy 3.6 ms
    # a byte at a time, cvtColor 0.04 ms
    if ch == 1:
        return cv2.cvtColor(np.ascontiguousarray(a[:, :, 0]), cv2.COLOR_GRAY2RGB)
    if ch == 4 or encoding.startswith("bgr"):
        code = {
            ("rgb", 4): cv2.COLOR_RGBA2RGB,
            ("bgr", 4): cv2.COLOR_BGRA2RGB,
            ("bgr", 3): cv2.COLOR_BGR2RGB,
        }[(encoding[:3], ch)]
        return cv2.cvtColor(np.ascontiguousarray(a), code)
    return np.ascontiguousarray(a)


def decode_compressed(fmt: str, data: bytes, max_pixels: int | None = None) -> np.ndarray:
    """RGB uint8 of a ``sensor_msgs/CompressedImage`` (``format`` e.g. ``jpeg``, ``png``,
    ``rgb8; jpeg compressed bgr8``): ValueError when the bytes do not decode."""
    import cv2

    if not len(data):
        raise ValueError(f"empty compressed image ('{fmt}')")
    img = cv2.imdecode(np.frombuffer(bytes(data), np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"compressed image ('{fmt}', {len(data)} B) does not decode")
    h, w = img.shape[:2]
    if max_pixels is not None and w * h > max_pixels:
        raise ValueError(f"image {w}x{h} larger than max_image_pixels ({max_pixels})")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
