"""The built-in layouts: the paper's three maps (reconstructed) and two of them with patrols.

The paper does not publish its maps; ``simple``, ``mixed`` and ``dense`` reconstruct Fig. 6, 8 and 10 at
the paper's scale (start (0, 0), goal (250, 250): a straight start-goal distance of 353.6 m).
"""

from __future__ import annotations

import dataclasses

from uav_rl.env.maps.spec import MapSpec, MovingObstacle

BUILTIN_MAPS: dict[str, MapSpec] = {
    "simple": MapSpec(
        name="simple",
        circles=((70, 40, 25), (125, 125, 40), (60, 170, 30), (190, 80, 30), (215, 190, 22)),
    ),
    "mixed": MapSpec(
        name="mixed",
        circles=((60, 110, 28), (170, 55, 25), (205, 175, 24)),
        rectangles=((20, 20, 70, 60), (95, 70, 150, 185), (150, 205, 230, 230), (-40, 150, 15, 200)),
    ),
    "dense": MapSpec(
        name="dense",
        circles=(
            (40, 30, 14), (90, 20, 16), (140, 40, 15), (200, 30, 14), (30, 90, 15), (80, 80, 18),
            (135, 100, 16), (190, 95, 15), (235, 120, 14), (45, 150, 16), (100, 140, 14), (150, 160, 18),
            (205, 160, 14), (70, 205, 15), (120, 210, 14), (175, 220, 16), (230, 200, 12),
        ),
        rectangles=((-10, 235, 40, 260), (245, 40, 270, 90)),
    ),
}
# The paper maps with patrols across the start-goal diagonal (ours; the paper's future work). Patrols may
# fly over static obstacles: they stand for aircraft and moving radar zones.
BUILTIN_MAPS["mixed_moving"] = dataclasses.replace(BUILTIN_MAPS["mixed"], name="mixed_moving", moving=(
    MovingObstacle(radius=10.0, speed=5.0, waypoints=((-20.0, 120.0), (110.0, -10.0)), offset=40.0),
    MovingObstacle(radius=9.0, speed=6.0, waypoints=((150.0, 90.0), (260.0, 120.0))),
    MovingObstacle(radius=10.0, speed=4.0, waypoints=((60.0, 150.0), (75.0, 280.0)), offset=60.0),
    MovingObstacle(radius=8.0, speed=7.0, mode="loop",
                   waypoints=((170.0, 245.0), (200.0, 300.0), (290.0, 300.0), (300.0, 190.0))),
))
BUILTIN_MAPS["dense_moving"] = dataclasses.replace(BUILTIN_MAPS["dense"], name="dense_moving", moving=(
    MovingObstacle(radius=8.0, speed=5.0, waypoints=((-30.0, 60.0), (60.0, -30.0)), offset=30.0),
    MovingObstacle(radius=8.0, speed=6.0, waypoints=((60.0, 170.0), (170.0, 60.0))),
    MovingObstacle(radius=9.0, speed=4.0, waypoints=((120.0, 250.0), (255.0, 170.0)), offset=50.0),
    MovingObstacle(radius=7.0, speed=8.0, waypoints=((0.0, 120.0), (0.0, 230.0), (110.0, 260.0)), offset=20.0),
))
MAP_NAMES = (*BUILTIN_MAPS, "random")
