"""Scene descriptions: our engine-free TOML format (see the README).

:func:`render.scene.loader.load_scene` validates a file into a
:class:`render.scene.description.Scene`; the engine turns that into Mitsuba
objects. Nothing here imports mitsuba.
"""
