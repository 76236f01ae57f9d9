"""The library's limits on what it reads and is asked to do, in one place.

Every input is checked against these before anything is allocated or
computed, and an input past one is refused with an error of the library's
family that names the limit (``f"... (at most {MAX_IMAGE_PIXELS} pixels)"``).
They are far beyond what real use needs -- a 16,000 x 16,000 photo, a model
of a million-pixel frame -- and well within what a 2-core, 24 GB machine can
do in seconds, so hostile or broken input fails fast instead of exhausting
memory or time.

Examples
--------
>>> MAX_IMAGE_PIXELS >= 16_000 * 16_000
True
"""

__all__ = ["MAX_IMAGE_PIXELS", "MAX_TEXT_BYTES", "MAX_JSON_DEPTH", "MAX_NUMBER_DIGITS", "MAX_MODEL_FILE_BYTES",
           "MAX_ARRAY_VALUES", "MAX_POINTS", "MAX_ITERATIONS", "MAX_STARTS", "MAX_FRAME_PIXELS", "MAX_LEVELS"]

#: Pixels of an image the library decodes or is handed (16,384 x 16,384).
MAX_IMAGE_PIXELS = 2 ** 28
#: Bytes of a text file it reads: a landmark file (.pts, .asf, .ljson), a boxes file.
MAX_TEXT_BYTES = 64 * 2 ** 20
#: Nesting of arrays and objects in any JSON it reads (files, model metadata, server bodies).
MAX_JSON_DEPTH = 64
#: Digits of a number in a text file or JSON (a float64 needs at most ~770).
MAX_NUMBER_DIGITS = 1000
#: Bytes of a model file.
MAX_MODEL_FILE_BYTES = 2 ** 31
#: Values of one array of a model file (declared in its header, checked before reading it).
MAX_ARRAY_VALUES = 2 ** 28
#: Landmarks of a shape.
MAX_POINTS = 100_000
#: Iterations per level of a fit (a criteria tuple's max_iter).
MAX_ITERATIONS = 10_000
#: Starts tried together by a fit.
MAX_STARTS = 1_000
#: Pixels of a model's reference frame (``frame_pixels`` and the frames of a model file).
MAX_FRAME_PIXELS = 10 ** 6
#: Levels of a model (resolutions of an AAM, pyramid levels of an ASM).
MAX_LEVELS = 16
#: The largest shape-prior weight of a fit (``prior_weight``): far past it a fit is the mean shape, posed.
MAX_PRIOR_WEIGHT = 1e6
