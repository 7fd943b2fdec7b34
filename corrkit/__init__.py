"""corrkit: dense correspondences between deformable 3D shapes.

The headless core (numpy/scipy only). Heavy modules are imported lazily so that the command line
starts instantly; import the submodules you need, e.g. ``from corrkit.shape import Shape``.
"""

__version__ = "0.1.0"
