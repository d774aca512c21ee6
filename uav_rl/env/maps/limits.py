"""What a map may hold: the limits a map file, a map and the grids over it are checked against.

Each limit has its unit and why it sits where it does. They bound what one map can cost before anything is
allocated for it, on the machine the project runs on (2 cores, 24 GiB; the tests cap a command at 4 GiB), and
every refusal is one :class:`~uav_rl.env.maps.MapError` line naming the limit and the value. The geodesic field's
budget is a config field, ``env.geodesic.max_cells`` (:class:`uav_rl.env.config.GeodesicConfig`), since a policy's
field resolution is a choice of its training.
"""

from __future__ import annotations

MAX_FILE_BYTES = 512 * 1024
"""Largest map file, bytes. PyYAML's pure-Python loader (the one that can count nodes as it builds them) read
0.83 MiB of circles in 4.1 s on this machine, so a file at the limit parses in a few seconds; the largest map
the other limits allow (1000 obstacles, 64 patrols of 32 waypoints) takes about 100 KiB."""
MAX_YAML_DEPTH = 16
"""Deepest nesting of YAML collections in a map file (the format needs 5: the map, ``moving``, an entry, its
``waypoints``, a point). Deeper documents are refused while they are read, before Python's recursion limit."""
MAX_YAML_NODES = 100_000
"""Most YAML nodes a map file may expand to, an alias counted at the size of what it repeats: a 435-byte
"billion laughs" document (issue 37's grew to 3.4 GB) is refused once this many are read. The largest map the
other limits allow has about 15,000."""

MAX_OBSTACLES = 1000
"""Most static obstacles (circles + rectangles) in a map. The exact reachability check compares every pair of
obstacles whose boxes touch (at worst all pairs: validating 1000 mutually overlapping circles took 2 s and 190 MB here, 1000 scattered
ones 0.02 s), and every step of the env tests every obstacle; the shipped maps hold at most 19."""
MAX_PATROLS = 64
"""Most moving obstacles (``moving`` entries) in a map: each is tested in every collision chord."""
MAX_WAYPOINTS = 32
"""Most waypoints of one patrol: the env finds a patrol's segment with one pass per segment of its cycle
(up to 2 x 32 - 2 for ``pingpong``) in every step."""
MAX_COORDINATE = 4.0e6
"""Largest magnitude of any coordinate or size in a map, m. The env computes in float32, which rounds positions
to 0.25 m between 2^21 and 2^22 m (2.1e6-4.2e6 m): an error of up to 0.125 m, about the 0.12 m by which the
swept test's chords cut the arc; beyond, the spacing doubles with every power of 2. A map is valid anywhere
inside (``tests/test_hostile_maps.py`` flies maps translated by up to 1e6 m); farther maps must be shifted
towards the origin."""

FLOOD_FILL_MAX_CELLS = 250_000
"""Most cells of one random layout's reachability grid (``env.random.grid_cell`` over the start-goal-obstacle
window, 69 x 69 cells with the defaults). The fill holds a few bytes a cell for each of ``random.batch``
layouts at once and runs up to one pass per cell: 64 layouts of 486 x 490 cells (``grid_cell=1.1``) took
140 MB and 5 s here."""
VISIBILITY_MAX_NODES = 2500
"""Most nodes of the visibility graph of the lower bound (:mod:`uav_rl.planners.visibility`): its weights are
``nodes^2`` float64 (50 MB at the limit). A map that would need more gets fewer polygon sides per circle (an
inscribed polygon with fewer sides still gives a lower bound), or the straight-line bound."""
VISIBILITY_MAX_TESTS = 10_000_000
"""Most segment-obstacle tests of the visibility graph (``nodes^2 / 2`` pairs x obstacles), the bound's time:
the ``dense`` map's 2.9e6 took 0.6 s here, so ~2 s at the limit; above it the bound takes fewer polygon sides,
as for :data:`VISIBILITY_MAX_NODES` (the shipped maps keep all 32)."""
