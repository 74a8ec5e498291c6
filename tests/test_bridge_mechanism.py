"""The bridge mechanism: round trip, structured errors, cache keys, atomic writes."""
from __future__ import annotations

import os
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from predgait import bridge
from predgait.errors import BridgeError


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PREDGAIT_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_client_does_not_import_opensim():
    import subprocess
    code = "import sys, predgait.bridge; sys.exit(1 if 'opensim' in sys.modules else 0)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_handler_versions_static():
    v = bridge.handler_versions()
    assert v["ping"] == "1" and v["echo"] == "1"


def test_cache_key_changes_with_params(tmp_path):
    m = tmp_path / "m.osim"
    m.write_text("<OpenSimDocument/>")
    k0 = bridge.cache_key("x", m, {"q": np.zeros(3)}, "1")
    assert k0 == bridge.cache_key("x", m, {"q": np.zeros(3)}, "1")
    assert k0 != bridge.cache_key("x", m, {"q": np.ones(3)}, "1")
    assert k0 != bridge.cache_key("x", m, {"q": np.zeros((3, 1))}, "1")
    assert k0 != bridge.cache_key("x", m, {"q": np.zeros(3, dtype=np.float32)}, "1")
    assert k0 != bridge.cache_key("x", m, {"q": np.zeros(3), "b": 1}, "1")
    assert k0 != bridge.cache_key("y", m, {"q": np.zeros(3)}, "1")
    assert k0 != bridge.cache_key("x", m, {"q": np.zeros(3)}, "2")
    assert k0 != bridge.cache_key("x", None, {"q": np.zeros(3)}, "1")
    m.write_text("<OpenSimDocument> </OpenSimDocument>")  # model content enters the key
    os.utime(m, ns=(1, 1))
    assert k0 != bridge.cache_key("x", m, {"q": np.zeros(3)}, "1")
    # dict order does not matter
    assert (bridge.cache_key("x", None, {"a": 1, "b": 2}, "1")
            == bridge.cache_key("x", None, {"b": 2, "a": 1}, "1"))


def test_atomic_write_leaves_no_temp(tmp_path):
    target = tmp_path / "sub" / "r.pkl"
    bridge._atomic_pickle(target, {"a": np.arange(4)})
    bridge._atomic_pickle(target, {"a": np.arange(5)})
    assert [p.name for p in target.parent.iterdir()] == ["r.pkl"]
    assert pickle.loads(target.read_bytes())["a"].shape == (5,)

    class Bad:
        def __reduce__(self):
            raise RuntimeError("cannot pickle")

    with pytest.raises(RuntimeError):
        bridge._atomic_pickle(target, {"a": Bad()})
    assert [p.name for p in target.parent.iterdir()] == ["r.pkl"]  # old file intact, no temp
    assert pickle.loads(target.read_bytes())["a"].shape == (5,)


@pytest.mark.opensim
def test_round_trip_and_cache(tmp_cache):
    if not bridge.available():
        pytest.skip("opensim not available to the bridge python")
    ping = bridge.call("ping", cache=False)
    assert ping["opensim_version"].startswith("4.")
    assert ping["casadi_loaded"] is False
    a = np.random.default_rng(0).normal(size=(7, 3))
    out = bridge.call("echo", a=a, name="x", n=3, nested={"l": [1.5, None]}, p=Path("/nonexistent"))
    assert np.array_equal(out["params"]["a"], a)
    assert out["params"]["nested"] == {"l": [1.5, None]} and out["params"]["p"] == "/nonexistent"
    files = list((tmp_cache / "bridge").rglob("*.pkl"))
    assert len(files) == 1
    # second call is served from the cache: poison the file to prove it is read
    with open(files[0], "wb") as fh:
        pickle.dump({"from": "cache"}, fh)
    assert bridge.call("echo", a=a, name="x", n=3, nested={"l": [1.5, None]},
                       p=Path("/nonexistent")) == {"from": "cache"}
    assert bridge.call("echo", cache=False, a=a, name="x", n=3, nested={"l": [1.5, None]},
                       p=Path("/nonexistent")) != {"from": "cache"}


@pytest.mark.opensim
def test_call_many_one_process(tmp_cache):
    if not bridge.available():
        pytest.skip("opensim not available to the bridge python")
    r = bridge.call_many([{"method": "ping"}, {"method": "ping"}], cache=False)
    assert r[0]["pid"] == r[1]["pid"]


@pytest.mark.opensim
def test_structured_errors(tmp_cache, tmp_path):
    if not bridge.available():
        pytest.skip("opensim not available to the bridge python")
    with pytest.raises(BridgeError, match="boom-42") as ei:
        bridge.call("fail", message="boom-42")
    assert ei.value.remote_type == "RuntimeError" and "Traceback" in ei.value.remote_traceback
    with pytest.raises(BridgeError, match="unknown bridge method 'no_such_method'"):
        bridge.call("no_such_method")
    with pytest.raises(BridgeError, match="model file not found"):
        bridge.call("model_info", model=tmp_path / "missing.osim")
    bad = tmp_path / "bad.osim"
    bad.write_text("this is not xml")
    with pytest.raises(BridgeError, match="model_info") as ei:
        bridge.call("model_info", model=bad)
    assert ei.value.remote_message
    assert str(ei.value).startswith(f"{bad}: OpenSim failed in 'model_info'") and "\n" not in str(ei.value)


def test_unavailable_python_gives_bridge_error(tmp_cache, monkeypatch):
    monkeypatch.setenv("PREDGAIT_OPENSIM_PYTHON", "/nonexistent/python")
    assert not bridge.available()
    with pytest.raises(BridgeError, match="not importable"):
        bridge.call("ping", cache=False)
