"""Every shipped scenario simulated once for its whole duration, shared by the tests that read
those runs (its constraints held, no deadlock, every goal reached), so the suite does not
simulate each of them twice."""
from functools import lru_cache
from pathlib import Path

from coord_ros.core.scenario import load_scenario
from coord_ros.core.simulation import simulate

SCENARIO_DIR = Path(__file__).parents[1] / 'config' / 'scenarios'


@lru_cache(maxsize=None)
def shipped_run(name):
    """``(scenario, recording)`` of shipped scenario ``name`` (its file's stem) over its whole
    duration with its own options."""
    scenario = load_scenario(SCENARIO_DIR / f'{name}.yaml')
    return scenario, simulate(scenario)
