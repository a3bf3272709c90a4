"""The only sub-package that imports mitsuba and drjit.

:func:`render.engine.setup.start` picks the variant and thread count after
checking the LLVM library; :class:`render.engine.renderer.Renderer` loads a
scene once and renders beauty passes and ground truth for any camera.
"""
