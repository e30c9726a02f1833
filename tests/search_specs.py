"""Small search specs shared by the search tests (paper world, fast kinematic runs)."""

from __future__ import annotations

from pathlib import Path

HEAD_ON = """
schema_version = 1
name = "headon_test"
[search]
generator = "head_on"
resolvers = {resolvers}
model = "kinematic"
objective = "{objective}"
budget = {budget}
seed = {seed}
[search.params]
heading_deg = 0.0
duration_factor = 1.2
physics_hz = 50
planner_hz = 50
log_hz = 10
[search.box]
miss_horizontal_m = [-0.15, 0.15]
miss_vertical_m = [-0.1, 0.1]
[search.optimiser]
method = "{method}"
population = {population}
"""

PAIRWISE = """
schema_version = 1
name = "pairwise_test"
[search]
generator = "random_pairwise"
resolvers = {resolvers}
model = "kinematic"
objective = "min_separation"
budget = {budget}
seed = {seed}
[search.params]
horizontal_speed_mps = [0.4, 0.6]
duration_factor = 1.5
physics_hz = {rate}
planner_hz = {rate}
log_hz = 10
[search.box]
relative_bearing_deg = [120.0, 180.0]
closing_speed_mps = [0.8, 1.0]
miss_horizontal_m = [0.0, 0.15]
miss_vertical_m = [-0.1, 0.1]
[search.optimiser]
method = "{method}"
population = {population}
"""


def write_spec(
    folder: Path,
    template: str,
    *,
    resolvers: str = '["none"]',
    objective: str = "min_separation",
    budget: int = 20,
    seed: int = 1,
    method: str = "differential_evolution",
    population: int = 5,
    rate: int = 50,
    name: str = "spec.toml",
) -> Path:
    """Fill a template and write it to ``folder/name``."""
    path = folder / name
    text = template.format(
        resolvers=resolvers,
        objective=objective,
        budget=budget,
        seed=seed,
        method=method,
        population=population,
        rate=rate,
    )
    path.write_text(text, encoding="utf-8")
    return path
