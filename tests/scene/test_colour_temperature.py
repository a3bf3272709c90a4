"""A light's colour temperature (render.scene.colour_temperature) against colour-science's Planckian locus.

Krystek's (1985) rational approximation of the Planckian locus in CIE 1960
uv (``colour.temperature.CCT_to_uv_Krystek1985``) is a closed form fitted to
Planck's law over 1000-15000 K within about 1e-4 in uv; the blackbody
integrated here must land on it within 1e-3 in xy wherever the locus lies
inside the sRGB gamut, at exactly the luminance asked for.
"""

from __future__ import annotations

import colour
import numpy as np
import pytest

from render.scene.colour_temperature import blackbody_rgb, luminance_of
from render.scene.description import Light

SRGB = colour.RGB_COLOURSPACES["sRGB"]


@pytest.mark.parametrize("temperature_k", [2000.0, 2700.0, 4000.0, 5500.0, 6500.0, 9000.0, 15000.0])
def test_the_colour_lies_on_the_planckian_locus(temperature_k):
    rgb = np.array(blackbody_rgb(temperature_k, 2.5))
    xyz = colour.RGB_to_XYZ(rgb, SRGB, illuminant=None, chromatic_adaptation_transform=None)
    reference = colour.UCS_uv_to_xy(colour.temperature.CCT_to_uv_Krystek1985(temperature_k))
    np.testing.assert_allclose(colour.XYZ_to_xy(xyz), reference, atol=1e-3)
    assert xyz[1] == pytest.approx(2.5, rel=1e-12)  # the luminance asked for (colour-science's sRGB Y row)
    assert luminance_of(rgb) == pytest.approx(2.5, rel=1e-12)


def test_warm_is_red_and_cold_is_blue():
    warm, cold = np.array(blackbody_rgb(2700.0, 1.0)), np.array(blackbody_rgb(10000.0, 1.0))
    assert warm[0] > warm[1] > warm[2] > 0 and cold[2] > cold[1] > cold[0] > 0


def test_below_the_gamut_blue_is_clipped_and_the_luminance_kept():
    rgb = blackbody_rgb(1200.0, 1.0)
    assert rgb[2] == 0.0 and rgb[0] > rgb[1] > 0.0
    assert luminance_of(rgb) == pytest.approx(1.0, rel=1e-12)


def test_a_light_takes_its_temperature_where_it_has_a_colour():
    light = Light(type="point", position=[0.0, 1.0, 0.0], intensity=[3.0, 3.0, 3.0], temperature_k=3200.0)
    assert light.rgb() == blackbody_rgb(3200.0, 3.0)
    assert Light(type="point", position=[0.0, 1.0, 0.0], intensity=[3.0, 3.0, 3.0], on=False).rgb() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="temperature_k: colours a point, spot, directional or constant light, not a envmap light"):
        Light(type="envmap", file="sky.exr", temperature_k=3200.0)
    with pytest.raises(ValueError, match="greater than or equal to 1000"):
        Light(type="point", position=[0.0, 1.0, 0.0], intensity=[3.0, 3.0, 3.0], temperature_k=500.0)
