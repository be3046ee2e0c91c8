"""Scenarios by name or by a path relative to the package, from any directory."""
import pytest

from coord_ros.cli import main
from coord_ros.core.errors import ScenarioError
from coord_ros.paths import find_scenario, load, shipped_scenarios


def test_shipped_scenarios_load_by_name_from_another_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    names = shipped_scenarios()
    assert {'three_unicycles_leader_follower', 'swap_twenty', 'two_unicycles'} <= set(names)
    for name in ('three_unicycles_leader_follower', 'three_unicycles_leader_follower.yaml',
                 'config/scenarios/three_unicycles_leader_follower.yaml'):
        sc = load(name)
        assert sc.name == 'three_unicycles_leader_follower'
        assert find_scenario(name).is_absolute()


def test_a_local_file_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'two_unicycles.yaml').write_text(
        'dt: 0.1\nduration: 1\nvehicles: [{id: a, model: unicycle, initial: [0, 0, 0]}]\n')
    assert load('two_unicycles.yaml').task.ids == ('a',)


def test_missing_names_and_directories_are_one_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    hint = r"no such file \(shipped scenarios.*did you mean 'three_unicycles_leader_follower'"
    with pytest.raises(ScenarioError, match=hint):
        load('three_uni')
    assert main(['check', str(tmp_path)]) == 2
    assert 'is a directory' in capsys.readouterr().err


def test_bringup_gives_the_nodes_the_file_a_name_stands_for(tmp_path, monkeypatch):
    from pathlib import Path
    from coord_ros.orchestration.graph import node_specs
    monkeypatch.chdir(tmp_path)
    sc = load('three_unicycles_leader_follower')
    specs = node_specs(sc, 'three_unicycles_leader_follower')
    files = {spec.parameters['scenario_file'] for spec in specs
             if 'scenario_file' in spec.parameters}
    assert len(files) == 1
    path = Path(files.pop())
    assert path.is_absolute() and path.is_file() and path.stem == sc.name
