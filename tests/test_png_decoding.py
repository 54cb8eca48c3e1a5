"""Frame decoding: prvd's PNG reader gives OpenCV's pixels bit for bit, whatever the encoding."""

import cv2
import numpy as np
import pytest

from prvd.demo import _decode_rgb8, read_png_rgb
from prvd.errors import DatasetError

P = cv2
ENCODINGS = {
    "none": [P.IMWRITE_PNG_COMPRESSION, 1, P.IMWRITE_PNG_FILTER, P.IMWRITE_PNG_FILTER_NONE],
    "sub-huffman": [P.IMWRITE_PNG_COMPRESSION, 1, P.IMWRITE_PNG_FILTER, P.IMWRITE_PNG_FILTER_SUB,
                    P.IMWRITE_PNG_STRATEGY, P.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY],
    "paeth": [P.IMWRITE_PNG_COMPRESSION, 6, P.IMWRITE_PNG_FILTER, P.IMWRITE_PNG_FILTER_PAETH],
    "adaptive": [P.IMWRITE_PNG_COMPRESSION, 9],
}


def _image() -> np.ndarray:
    """A 160x120 RGB image with flat regions, gradients and noise (every byte value occurs)."""
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:120, 0:160]
    rgb = np.stack([x * 1.6, y * 2.1, (x + y) % 256], axis=-1) + rng.normal(0, 20, (120, 160, 3))
    rgb[40:80, 50:110] = (220, 30, 30)
    return np.clip(np.round(rgb), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("encoding", sorted(ENCODINGS))
def test_png_frames_decode_as_opencv_decodes_them(tmp_path, encoding):
    rgb = _image()
    f = tmp_path / "000000.png"
    assert cv2.imwrite(str(f), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), ENCODINGS[encoding])
    got = read_png_rgb(f)
    np.testing.assert_array_equal(got, rgb)
    np.testing.assert_array_equal(got, cv2.imread(str(f))[:, :, ::-1])
    got[0, 0] = 0  # frames are the caller's to draw on
    # The encodings prvd writes take the fast path; the others fall back to OpenCV.
    fast = _decode_rgb8(f.read_bytes())
    assert (fast is not None) == (encoding in ("none", "sub-huffman"))


def test_truncated_png_is_a_dataset_error(tmp_path):
    f = tmp_path / "000000.png"
    assert cv2.imwrite(str(f), _image(), ENCODINGS["sub-huffman"])
    f.write_bytes(f.read_bytes()[:3000])
    with pytest.raises(DatasetError, match="000000.png: unreadable image"):
        read_png_rgb(f)
    with pytest.raises(DatasetError, match="missing.png: unreadable image"):
        read_png_rgb(tmp_path / "missing.png")
