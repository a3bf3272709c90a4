"""Camera math in plain numpy: intrinsics, extrinsics, projection, distortion
and thin-lens optics, in OpenCV conventions (``DESIGN.md``).

The projection and distortion functions use only arithmetic, so the engine
evaluates the very same functions on Dr.Jit arrays inside the ray generator.
"""
