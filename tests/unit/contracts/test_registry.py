"""Plugin discovery through entry points: built-in and third-party tasks found alike, broken and duplicate
entries reported while the rest keep working, close-match suggestions, the disable variables."""

import pytest

from exotask.contracts.registry import discover_readers, discover_tasks
from exotask.contracts.registry import discover_tasks as discover
from exotask.contracts.task import Task
from exotask.errors import PluginError


def test_builtin_gait_phase_is_found_through_entry_points():
    reg = discover()
    entry = reg.get("gait_phase")
    assert entry.distribution == "exotask"
    assert entry.target == "exotask_plugins.gait_phase:GaitPhaseTask"
    assert issubclass(entry.cls, Task)


def test_third_party_plugin_from_package_metadata(plugin_path):
    plugin_path("demo")
    reg = discover()
    entry = reg.get("stance")
    assert (entry.distribution, entry.version) == ("exotask-demo-stance", "0.1.0")
    assert entry.cls.attach == "block3"
    assert "gait_phase" in reg.names()


def test_broken_plugin_is_listed_and_the_rest_keep_working(plugin_path):
    plugin_path("demo", "broken")
    reg = discover()
    broken = {e.name: e for e in reg.broken}
    assert "import failed: ModuleNotFoundError" in broken["broken_task"].error
    assert "subclass of exotask.api.Task" in broken["not_a_task"].error
    assert {"gait_phase", "stance"} <= set(reg.names())
    with pytest.raises(PluginError, match="task 'broken_task' from exotask-broken 0.3.0 is broken"):
        reg.get("broken_task")


def test_two_distributions_claiming_one_name_is_an_error_naming_both(plugin_path):
    plugin_path("demo", "dupe")
    reg = discover()
    with pytest.raises(PluginError) as exc:
        reg.get("stance")
    msg = str(exc.value)
    assert "exotask-demo-stance 0.1.0" in msg and "exotask-dupe 0.2.0" in msg
    assert reg.get("gait_phase").ok


def test_unknown_task_suggests_close_names():
    with pytest.raises(PluginError, match="did you mean gait_phase"):
        discover().get("gait_phas")


def test_disable_env_hides_a_task(plugin_path, monkeypatch):
    plugin_path("demo", "broken")
    monkeypatch.setenv("EXOTASK_DISABLE_TASKS", "broken_task,not_a_task")
    assert discover().broken == []


def test_disable_variables_are_per_plugin_group(plugin_path, monkeypatch):
    plugin_path("demo", "reader")
    monkeypatch.setenv("EXOTASK_DISABLE_TASKS", "stance,demo_npz")
    assert "stance" not in discover_tasks().names() and "demo_npz" in discover_readers().names()
    monkeypatch.setenv("EXOTASK_DISABLE_READERS", "demo_npz")
    monkeypatch.delenv("EXOTASK_DISABLE_TASKS")
    assert "stance" in discover_tasks().names() and "demo_npz" not in discover_readers().names()
