"""The shipped scenes load with the paper's counts and pass the independent shapely checks."""

import numpy as np
import pytest

import scenarios
from test_scenarios_checks import npc_path_clear, task_violations

FRAGMENT_SPLITS = {"train": 100, "val": 20, "dyn-train": 400, "dyn-val": 20}


def test_available_names():
    names = set(scenarios.available())
    expected = {"map1", "map2", "map3"} | {f"fragment{k}" for k in range(12)}
    expected |= {f"fragment{k}-{s}" for k in range(12) for s in FRAGMENT_SPLITS}
    expected |= {f"map{m}-dyn-{n}" for m in (2, 3) for n in range(0, 71, 10)}
    assert expected <= names
    with pytest.raises(KeyError, match="no shipped scene"):
        scenarios.load("map9")


@pytest.mark.parametrize("name", ["map1", "map2", "map3"])
def test_evaluation_maps(name):
    scene = scenarios.load(name)
    assert scene.size == (100.0, 60.0) and len(scene.tasks) == 20 and scene.boxes
    for task in scene.tasks:
        assert task_violations(scene, task) == []
        assert np.hypot(*(task.goal[:2] - task.start[:2])) >= 50.0 - 3.0   # authors' tasks: >= 50 m centre to centre


@pytest.mark.parametrize("k", range(12))
def test_fragments(k):
    assert scenarios.load(f"fragment{k}").tasks == ()
    for split, count in FRAGMENT_SPLITS.items():
        scene = scenarios.load(f"fragment{k}-{split}")
        assert scene.size == (40.0, 40.0)
        assert len(scene.tasks) + scene.meta["dropped"]["count"] == count
        assert len(scene.tasks) >= count - 3
        dynamic = split.startswith("dyn")
        for i, task in enumerate(scene.tasks):
            assert len(task.npcs) == (1 if dynamic else 0)
            # the scripts end braking: checking until just after they end covers every later step
            steps = (len(task.npcs[0].controls) + 1) * 10 if dynamic and i % 4 == 0 else 0
            assert task_violations(scene, task, horizon_steps=steps, stride=5) == [], (scene.name, i)


@pytest.mark.parametrize("m", [2, 3])
def test_dynamic_maps(m):
    full = scenarios.load(f"map{m}-dyn-70")
    assert len(full.tasks) == 10 and all(len(t.npcs) == 70 for t in full.tasks)
    assert full.meta["npc_sets"][0]["seed"] == [m, 0]
    for n in range(0, 71, 10):
        scene = scenarios.load(f"map{m}-dyn-{n}")
        assert len(scene.tasks) == 10 and all(len(t.npcs) == n for t in scene.tasks)
    clear = []
    for task in full.tasks[::2]:          # each NPC set once (the two pairs share it)
        steps = max(len(n.controls) for n in task.npcs) * 10 + 10
        assert task_violations(full, task, horizon_steps=steps, stride=10) == []
        clear += [npc_path_clear(full, npc, steps, stride=10) for npc in task.npcs[:20]]
    assert np.mean(clear) >= 0.99
