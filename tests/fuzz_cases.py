"""The bad-input tables the fuzz tests share: invalid overrides and map files, each with its refusal's first line.

Each entry holds the exact first line of the refusal, written out by hand. Range errors are our own
validation (``FIELD=VALUE: must be ...``; env fields are named as ``EnvConfig`` names them); wrong types are
refused by Hydra while it composes, and its cause says what the value could not become.
tests/test_fuzz_config.py checks them through ``check_train``, tests/test_fuzz_cli.py through the command line.
"""

from __future__ import annotations

from hypothesis import strategies as st

from uav_rl.config import ConfigError
from uav_rl.env.maps import MapError

# override key -> (the error type, {bad value in range-checked fields: the refusal's first line}).
RANGE: dict[str, tuple[type[Exception], dict[str, str]]] = {
    "algo.fd.k": (ConfigError, {
        "1": "algo.fd.k=1.0: must be a finite number > 1",
        "0.5": "algo.fd.k=0.5: must be a finite number > 1",
        "-2": "algo.fd.k=-2.0: must be a finite number > 1",
        "nan": "algo.fd.k=nan: must be a finite number > 1",
        "inf": "algo.fd.k=inf: must be a finite number > 1",
    }),
    "algo.fd.num_segments": (ConfigError, {
        "0": "algo.fd.num_segments=0: must be an integer >= 1",
        "-3": "algo.fd.num_segments=-3: must be an integer >= 1",
        "200": "algo.fd.num_segments=200: must be <= 128 with algo.fd.k=2 (k ** (num_segments - 1) must stay finite "
               "in float32)",
    }),
    "algo.clip_epsilon": (ConfigError, {
        "0": "algo.clip_epsilon=0.0: must be > 0",
        "inf": "algo.clip_epsilon=inf: must be a finite number > 0",
    }),
    "algo.action_std_decay": (ConfigError, {
        "nan": "algo.action_std_decay=nan: must be a finite number >= 0",
        "-1": "algo.action_std_decay=-1.0: must be a finite number >= 0",
    }),
    "algo.hidden_sizes": (ConfigError, {
        "[100000000]": "algo.hidden_sizes=[100000000]: must be layers at most 65536 wide with at most 2**25 weights "
                       "between them (0.5 GiB a network with its gradients and Adam's moments)",
    }),
    "eval.seed_offset": (ConfigError, {
        "-5": "eval.seed_offset=-5: must be an integer in [0, 2**63 - 1]",
    }),
    "num_threads": (ConfigError, {
        "0": "num_threads=0: must be an integer >= 1",
        "100000": "num_threads=100000: must be an integer in [1, 1024]",
    }),
    "algo.gamma": (ConfigError, {
        "0": "algo.gamma=0.0: must be in (0, 1]",
        "-0.1": "algo.gamma=-0.1: must be in (0, 1]",
        "1.01": "algo.gamma=1.01: must be in (0, 1]",
        "nan": "algo.gamma=nan: must be in (0, 1]",
    }),
    "algo.lmbda": (ConfigError, {
        "-0.01": "algo.lmbda=-0.01: must be in [0, 1]",
        "1.5": "algo.lmbda=1.5: must be in [0, 1]",
        "nan": "algo.lmbda=nan: must be in [0, 1]",
    }),
    "algo.lr_actor": (ConfigError, {
        "0": "algo.lr_actor=0.0: must be a finite number > 0",
        "-1e-3": "algo.lr_actor=-0.001: must be a finite number > 0",
        "nan": "algo.lr_actor=nan: must be a finite number > 0",
        "inf": "algo.lr_actor=inf: must be a finite number > 0",
    }),
    "algo.lr_critic": (ConfigError, {
        "0": "algo.lr_critic=0.0: must be a finite number > 0",
        "-1": "algo.lr_critic=-1.0: must be a finite number > 0",
        "inf": "algo.lr_critic=inf: must be a finite number > 0",
    }),
    "algo.fd.weights": (ConfigError, {  # the fdppo default has algo.fd.num_segments=6
        "[1,2]": "algo.fd.weights=[1, 2]: must be a list of algo.fd.num_segments=6 numbers",
        "[1,1,1,1,1,-1]": "algo.fd.weights=[1, 1, 1, 1, 1, -1]: must be finite, non-negative numbers",
        "[1,1,1,1,1,nan]": "algo.fd.weights=[1, 1, 1, 1, 1, nan]: must be finite, non-negative numbers",
        "bogus": "algo.fd.weights='bogus': must be one of ('geometric', 'uniform', 'sqrt') or a list",
    }),
    "algo.fd.critic_heads": (ConfigError, {
        "both": "algo.fd.critic_heads='both': must be one of ('shared', 'per_segment')",
        "none": "algo.fd.critic_heads='none': must be one of ('shared', 'per_segment')",
        "1": "algo.fd.critic_heads='1': must be one of ('shared', 'per_segment')",
    }),
    "env.num_envs": (ConfigError, {
        "0": "env.num_envs=0: must be an integer >= 1",
        "-4": "env.num_envs=-4: must be an integer >= 1",
    }),
    "total_frames": (ConfigError, {
        "0": "total_frames=0: must be an integer >= 1",
        "-10": "total_frames=-10: must be an integer >= 1",
    }),
    "env.speed": (ValueError, {
        "0": "speed=0.0: must be a finite number > 0",
        "-15": "speed=-15.0: must be a finite number > 0",
        "nan": "speed=nan: must be a finite number > 0",
    }),
    "env.integrator": (ValueError, {
        "euler": "integrator='euler': must be one of ('rk4', 'exact')",
        "RK4": "integrator='RK4': must be one of ('rk4', 'exact')",
        "": "integrator='': must be one of ('rk4', 'exact')",
    }),
    "env.observation": (ValueError, {
        "pixels": "observation='pixels': must be one of ('paper', 'sensor', 'sensor_geodesic')",
        "": "observation='': must be one of ('paper', 'sensor', 'sensor_geodesic')",
    }),
    "env.max_steps": (ValueError, {
        "0": "max_steps=0: must be an integer >= 1",
        "-1": "max_steps=-1: must be an integer >= 1",
    }),
    "env.map": (MapError, {
        "nowhere": "map='nowhere': not a built-in map ['simple', 'mixed', 'dense', 'mixed_moving', 'dense_moving', 'random'] nor a YAML file",
        "nowhere.yaml": "map='nowhere.yaml': file not found",
        "/dev/null/x.yaml": "map='/dev/null/x.yaml': file not found",
    }),
    "env.random.num_circles": (ValueError, {
        "[5,2]": "random.num_circles=[5, 2]: must be [low, high] with low <= high",
        "[-1,3]": "random.num_circles=[-1, 3]: must be integers >= 0",
    }),
}
# override key -> {value of the wrong type: the first line of the ValidationError Hydra's refusal wraps}.
WRONG_TYPE: dict[str, dict[str, str]] = {
    "algo.fd.k": {"abc": "Value 'abc' of type 'str' could not be converted to Float"},
    "algo.fd.num_segments": {
        "1.5": "Value '1.5' of type 'float' could not be converted to Integer",
        "x": "Value 'x' of type 'str' could not be converted to Integer",
    },
    "algo.gamma": {"g": "Value 'g' of type 'str' could not be converted to Float"},
    "env.num_envs": {"two": "Value 'two' of type 'str' could not be converted to Integer"},
    "total_frames": {"1e9x": "Value '1e9x' of type 'str' could not be converted to Integer"},
    "env.max_steps": {"true": "Value 'True' of type 'bool' could not be converted to Integer"},
}
CASES = sorted({(key, value) for key, (_, lines) in RANGE.items() for value in lines}
               | {(key, value) for key, lines in WRONG_TYPE.items() for value in lines})
# The same values as strategies, for fuzzing combinations of them.
INVALID = {key: st.sampled_from(sorted(v for k, v in CASES if k == key)) for key in sorted({k for k, _ in CASES})}


# map file text -> the refusal's first line ({path} is the file).
MAP_ERRORS = {
    "start: [0, 0\n": "map='{path}': broken YAML (while parsing a flow sequence)",
    "- just\n- a list\n": "map='{path}': must hold a mapping with keys ['start', 'goal', 'goal_radius', 'bounds', "
                          "'circles', 'rectangles', 'moving'], got list",
    "goal: [250, 250]\ncircles: [[0, 0, 5]]\n": "map.start=[0.0, 0.0]: lies inside an obstacle",
    "goal: [5000, 0]\n": "map.goal=[5000.0, 0.0]: must lie strictly inside bounds [[-300.0, 800.0], [-300.0, 800.0]]",
    "circles: [[10, 10, -3]]\n": "map.circles[0]=[10.0, 10.0, -3.0]: radius must be > 0",
    "rectangles: [[50, 50, 40, 60]]\n": "map.rectangles[0]=[50.0, 50.0, 40.0, 60.0]: need x_min < x_max and "
                                        "y_min < y_max",
    "goal: [250, 250]\nwalls: []\n": "map: unknown key(s) ['walls']; allowed: ['start', 'goal', 'goal_radius', "
                                     "'bounds', 'circles', 'rectangles', 'moving']",
    "goal: [1, 1]\n": "map.start=[0.0, 0.0]: lies inside the goal circle (goal [1.0, 1.0], goal_radius 12.0); the "
                      "episode would end before it starts",
}
MAP_FILES = list(MAP_ERRORS)  # broken YAML, not a mapping, start in an obstacle, goal out of bounds, ...
