"""8-bit sRGB encoding against colour-science's own transfer function."""

import colour
import numpy as np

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
