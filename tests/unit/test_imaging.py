"""Every image encoding a ROS camera driver may send decodes to the same RGB picture (row
padding and byte order honoured); malformed images are one ValueError naming the cause."""

import cv2
import numpy as np
import pytest

from visarm_core.imaging import ENCODINGS, decode_compressed, decode_raw

# a smooth colour picture (chroma subsampling and debayering are exact enough on it)
Y, X = np.mgrid[0:48, 0:64]
RGB = np.stack([60 + 2 * X, 40 + 3 * Y, 200 - X - Y], axis=2).astype(np.uint8)


def _mosaic(pattern: str) -> np.ndarray:
    m = np.zeros(RGB.shape[:2], np.uint8)
    for (dy, dx), c in zip([(0, 0), (0, 1), (1, 0), (1, 1)], pattern):
        m[dy::2, dx::2] = RGB[dy::2, dx::2, "rgb".index(c)]
    return m


def _yuv422(order: str) -> np.ndarray:
    r, g, b = (RGB[..., i].astype(np.float32) / 255 for i in range(3))
    y = 16 + 65.481 * r + 128.553 * g + 24.966 * b  # BT.601 video range, as cameras send it
    u = 128 - 37.797 * r - 74.203 * g + 112.0 * b
    v = 128 + 112.0 * r - 93.786 * g - 18.214 * b
    u2, v2 = (u[:, 0::2] + u[:, 1::2]) / 2, (v[:, 0::2] + v[:, 1::2]) / 2
    out = np.zeros((RGB.shape[0], RGB.shape[1], 2), np.float32)
    if order == "uyvy":
        out[:, 0::2, 0], out[:, 1::2, 0], out[:, :, 1] = u2, v2, y
    else:
        out[:, :, 0], out[:, 0::2, 1], out[:, 1::2, 1] = y, u2, v2
    return np.rint(out).astype(np.uint8)


def _encode(encoding: str) -> tuple[np.ndarray, int]:
    """The picture in ``encoding``, and the largest pixel error its decoding may have."""
    if encoding in ("rgb8", "bgr8"):
        return (RGB if encoding == "rgb8" else RGB[:, :, ::-1]), 0
    if encoding in ("rgba8", "bgra8"):
        base = RGB if encoding == "rgba8" else RGB[:, :, ::-1]
        return np.concatenate([base, np.full_like(RGB[:, :, :1], 255)], axis=2), 0
    if encoding in ("mono8", "mono16"):
        g = RGB[:, :, 1]
        return (g if encoding == "mono8" else g.astype(np.uint16) * 16), 1  # a 12-bit sensor
    if encoding in ("rgb16", "bgr16"):
        base = RGB if encoding == "rgb16" else RGB[:, :, ::-1]
        return base.astype(np.uint16) * 257, 1
    if encoding.startswith("bayer_"):
        return _mosaic(encoding[6:10]), 12
    return _yuv422("uyvy" if encoding == "yuv422" else "yuyv"), 6


def _expected(encoding: str) -> np.ndarray:
    if encoding.startswith("mono"):
        g = RGB[:, :, 1].astype(float)
        g = g * 255 / g.max() if encoding == "mono16" else g
        return np.repeat(g[:, :, None], 3, axis=2)
    if encoding in ("rgb16", "bgr16"):
        return RGB.astype(float) * 255 / RGB.max()
    return RGB.astype(float)


CASES = [(e, False) for e in ENCODINGS] + [(e, True) for e in ENCODINGS if "16" in e]


@pytest.mark.parametrize("encoding, bigendian", CASES)
@pytest.mark.parametrize("pad", [0, 7])
def test_every_encoding_decodes_to_the_same_picture(encoding, bigendian, pad):
    a, tol = _encode(encoding)
    if a.dtype == np.uint16:  # byte order matters for 16-bit data only
        a = a.astype(">u2" if bigendian else "<u2")
    rows = a.reshape(a.shape[0], -1).view(np.uint8)
    step = rows.shape[1] + pad  # a driver's row padding
    data = np.zeros((a.shape[0], step), np.uint8)
    data[:, : rows.shape[1]] = rows
    out = decode_raw(encoding, a.shape[1], a.shape[0], step, data.tobytes(), bigendian)
    assert out.shape == RGB.shape and out.dtype == np.uint8
    inner = (slice(2, -2), slice(2, -2))  # debayering's borders
    err = np.abs(out.astype(float) - _expected(encoding))[inner].max()
    assert err <= tol, (encoding, err)


@pytest.mark.parametrize("fmt", ["jpeg", "png"])
def test_compressed_images_decode(fmt):
    ok, buf = cv2.imencode("." + ("jpg" if fmt == "jpeg" else fmt), RGB[:, :, ::-1])
    out = decode_compressed(fmt, buf.tobytes())
    assert np.abs(out.astype(float) - RGB).max() <= (12 if fmt == "jpeg" else 0)


@pytest.mark.parametrize(
    "args, cause",
    [
        (("rgb8", 0, 10, 0, b""), "empty image"),
        (("rgb8", 4, 4, 12, b"\0" * 20), "too short"),
        (("rgb8", 4, 4, 8, b"\0" * 64), "too short"),  # a step smaller than a row
        (("yuv422", 3, 2, 6, b"\0" * 12), "odd width"),
        (("32FC1", 4, 4, 16, b"\0" * 64), "unsupported image encoding"),
        (("rgb8", 5000, 5000, 15000, b""), "larger than max_image_pixels"),
    ],
)
def test_malformed_raw_images_name_their_cause(args, cause):
    with pytest.raises(ValueError, match=cause):
        decode_raw(*args, max_pixels=10_000_000)


def test_undecodable_compressed_bytes_name_their_cause():
    with pytest.raises(ValueError, match="does not decode"):
        decode_compressed("jpeg", b"not a jpeg at all")
    with pytest.raises(ValueError, match="empty"):
        decode_compressed("png", b"")
