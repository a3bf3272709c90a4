"""The sensor stage (numpy only): radiance -> photons -> electrons -> raw DN.

:mod:`.photometry` (camera equation, cos^4 and optical vignetting),
:mod:`.channels` (what each rendered channel means in photons; spectral
sensitivities), :mod:`.cfa` (Bayer layout), :mod:`.noise` (fixed-pattern and
temporal noise), :mod:`.exposure` (automatic exposure), :mod:`.model` (the
whole chain, :func:`~render.sensor.model.simulate`) and
:mod:`.rolling_shutter` (row timing, time slices).
"""
