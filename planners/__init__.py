"""planners: minimum-risk path planning on a grid's threat map (paper §5-§7, §9)."""

from .path import NoPathError, Path, path_from_cells
from .weights import link_weights

__all__ = ["NoPathError", "Path", "path_from_cells", "link_weights"]
