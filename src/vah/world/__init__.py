"""World: the grid, its stations and the t = 0 allocation (first in the data flow)."""

from vah.world.allocation import Allocation, Job, allocate, station_quotas
from vah.world.grid import INF, Cell, Grid, format_map, parse_map, read_map
from vah.world.layout import DEFAULT_LAYOUT, Layout, generate_stations, load_layout

__all__ = [
    "INF",
    "Allocation",
    "Cell",
    "DEFAULT_LAYOUT",
    "Grid",
    "Job",
    "Layout",
    "allocate",
    "format_map",
    "generate_stations",
    "load_layout",
    "parse_map",
    "read_map",
    "station_quotas",
]
