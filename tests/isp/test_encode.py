"""8-bit sRGB encoding against colour-science's own transfer function."""

import colour
import numpy as np
import pytest

from render.isp import encode


def _reference(x):
    return np.round(255.0 * colour.cctf_encoding(np.clip(x, 0.0, 1.0), function="sRGB")).astype(np.uint8)


def test_equals_colour_science_everywhere(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    encode.srgb8_thresholds.cache_clear()
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.random(1_000_000), rng.random(100_000) * 0.01, np.linspace(-0.5, 1.5, 200_001)]).astype(np.float32)
    t = encode.srgb8_thresholds()
    # float32 inputs within 2 ulp of a threshold may round either way (round-half-even
    # at exactly k - 1/2); everywhere else the table must equal colour-science exactly
    x64 = x.astype(np.float64)
    i = np.clip(np.searchsorted(t, x64), 1, t.size - 1)
    gap = np.minimum(np.abs(x64 - t[i - 1]), np.abs(x64 - t[i]))
    near = gap <= 2 * np.spacing(np.abs(x))
    ours, ref = encode.srgb_8bit(x), _reference(x.astype(np.float64))
    print(f"sRGB 8-bit vs colour-science over {x.size} values: {int(np.sum(ours[~near] != ref[~near]))} differ away from a "
          f"threshold (limit 0), {int(np.sum(ours[near] != ref[near]))} of {int(near.sum())} within 2 ulp of one (limit: 1 code)")
    assert np.array_equal(ours[~near], ref[~near])
    assert np.abs(ours.astype(int) - ref).max() <= 1
    # every code value 0..255 is produced, at the code's own exact linear value
    codes = np.arange(256)
    assert np.array_equal(encode.srgb_8bit(colour.cctf_decoding(codes / 255.0, function="sRGB")), codes)


def test_cache_is_written_once_and_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    encode.srgb8_thresholds.cache_clear()
    assert not encode.thresholds_cached()
    first = encode.srgb8_thresholds()
    assert encode.thresholds_cached() and encode.thresholds_path().parent == tmp_path / "render"
    encode.srgb8_thresholds.cache_clear()
    np.testing.assert_array_equal(encode.srgb8_thresholds(), first)
    # a corrupt cache is recomputed, not trusted
    encode.thresholds_path().write_bytes(b"garbage")
    encode.srgb8_thresholds.cache_clear()
    np.testing.assert_array_equal(encode.srgb8_thresholds(), first)
    encode.srgb8_thresholds.cache_clear()


def _threshold_count(x):
    """The encoding's definition: how many thresholds lie at or below x, compared in float64 (exact for both types)."""
    return np.searchsorted(encode.srgb8_thresholds(), np.nan_to_num(np.asarray(x, np.float64), nan=0.0), side="right")


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_bucket_table_gives_the_threshold_count_exactly(dtype):
    """At every threshold, one ulp either side, every bucket's first and last value, and the special values."""
    t = encode.srgb8_thresholds().astype(dtype)
    uint, shift = encode._BUCKET_BITS[np.dtype(dtype)]
    buckets = np.arange((int(np.array(1.0, dtype).view(uint)) >> shift) + 1, dtype=uint)
    edges = np.concatenate([(buckets << uint(shift)).view(dtype), ((buckets << uint(shift)) | uint((1 << shift) - 1)).view(dtype)])
    x = np.concatenate([np.nextafter(t, dtype(-1)), t, np.nextafter(t, dtype(2)), edges[edges <= 1],
                        np.random.default_rng(2).random(200_000).astype(dtype),
                        np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, -1e-30, 1.0, 1.0 + 1e-6, 7.0], dtype)])
    ours = encode.srgb_8bit(x)
    assert ours.dtype == np.uint8
    assert np.array_equal(ours, _threshold_count(x))


def test_other_input_types_are_encoded_as_float64():
    x = np.array([0.0, 0.2, 0.5, 1.0, 3.0])
    for a in (x.astype(np.float16), (x > 0.4).astype(np.int64), [0.0, 0.2, 0.5, 1.0, 3.0]):
        assert np.array_equal(encode.srgb_8bit(a), _threshold_count(np.asarray(a, np.float64)))
