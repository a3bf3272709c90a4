"""The image pipeline: raw DN to display sRGB (demosaic, white balance, colour, encoding)."""
