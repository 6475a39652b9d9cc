"""The paper's image-based contact-angle path (section 5.1): stress-contour rendering of a
particle state and OpenCV extraction of θf, θm, θr. NumPy/OpenCV/Matplotlib (the `vision`
extra: pip install 'diffterra[vision]'); no JAX needed."""

from . import _dependencies  # noqa: F401  (first: says which extra is missing)
from ._extract import ExtractionSettings as ExtractionSettings
from ._extract import ImageAngles as ImageAngles
from ._extract import ImageError as ImageError
from ._extract import contact_angles_from_image as contact_angles_from_image
from ._extract import load_image as load_image
from ._render import RenderSettings as RenderSettings
from ._render import render_stress_image as render_stress_image
from ._render import save_png as save_png
from ._render import stress_measure as stress_measure
from ._synthetic import draw_contact_image as draw_contact_image
from ._synthetic import synthetic_wheel_state as synthetic_wheel_state

#: the public API (what `from ... import *` and the API reference take)
__all__ = [
    "ExtractionSettings",
    "ImageAngles",
    "ImageError",
    "contact_angles_from_image",
    "load_image",
    "RenderSettings",
    "render_stress_image",
    "save_png",
    "stress_measure",
    "draw_contact_image",
    "synthetic_wheel_state",
]

