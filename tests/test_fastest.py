"""--backend auto (engine.fastest): the backend bench measured fastest per body and device, among
those that can run here; the platform's default where nothing was measured."""

import pytest

from cmsweep.engine import fastest, resolve_backend


def rows(**rates):
    return [{"model": "insect", "backend": b.replace("_", " "), "rate": r} for b, r in rates.items()]


def test_auto_takes_the_fastest_measured_backend_of_the_body(monkeypatch, tmp_path):
    monkeypatch.setenv("CMSWEEP_FASTEST", str(tmp_path / "f.json"))
    assert resolve_backend("auto", "insect") == "mujoco"             # nothing measured, a CPU
    picked = fastest.record(rows(mjx=1e5, **{"mujoco_(16_cores)": 3e5}) +
                            [{"model": "insect", "backend": "mjx", "rate": 9e9, "tangent": True}])
    assert picked == {"insect": "mujoco"}                            # tangent rows are no backend's rate
    assert resolve_backend("auto", "insect") == "mujoco"
    fastest.record(rows(warp=3e6))                                   # a later bench adds to the body
    monkeypatch.setitem(fastest.RUNNABLE, "warp", lambda: True)
    assert resolve_backend("auto", "insect") == "warp"
    monkeypatch.setitem(fastest.RUNNABLE, "warp", lambda: False)     # warp-lang not installed here
    assert resolve_backend("auto", "insect") == "mujoco"
    assert resolve_backend("auto", "muscle_joint") == "mujoco"       # another body: not measured


def test_a_damaged_table_is_no_measurement(monkeypatch, tmp_path):
    f = tmp_path / "f.json"
    f.write_text("{not json")
    monkeypatch.setenv("CMSWEEP_FASTEST", str(f))
    assert fastest.load() == {}
    assert resolve_backend("auto", "insect") == "mujoco"


@pytest.mark.parametrize("backend", ["cuda", "warps"])
def test_unknown_backends_are_refused(backend):
    from cmsweep.errors import InputError
    with pytest.raises(InputError, match="unknown backend"):
        resolve_backend(backend)
