"""The image path needs OpenCV and Matplotlib (the `vision` extra): checked on import of
`diffterra.vision`, with a message that names the extra."""

from .._optional import require

require("cv2", "diffterra.vision")
require("matplotlib", "diffterra.vision")
