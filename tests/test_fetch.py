"""The data lookup's last step: files fetched from their pinned GitHub commits into the cache.

A local HTTP server on 127.0.0.1 plays raw.githubusercontent.com, serving the reference copy of
the data laid out as ``<owner>/<repo>/<commit>/<path>``; ``$PREDGAIT_DATA`` points at an empty
folder (so ``../shared/data`` is not looked at), ``$PREDGAIT_CACHE`` at a fresh one."""
from __future__ import annotations

import functools
import hashlib
import http.server
import json
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from predgait import fetch, paths
from predgait.data.subject import SubjectFiles
from predgait.errors import DataError

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
GAIT2D = REPO / "configs" / "gait2d_predictive.toml"
SOLVE_GROUPS = ("predictcpgait", "opensim-models")

pytestmark = pytest.mark.skipif(not SHARED.is_dir(), reason="needs the reference copy of the data (../shared/data)")


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def _serve(folder: Path):
    """An HTTP server of ``folder`` on 127.0.0.1 (a free port) in a daemon thread."""
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(folder)))
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv, f"http://127.0.0.1:{srv.server_address[1]}/"


def _layout(folder: Path, groups=SOLVE_GROUPS) -> Path:
    """``folder/<owner>/<repo>/<commit>/<path>`` → the reference files (symlinks)."""
    for e in fetch.registry():
        if e.group in groups:
            dst = folder / e.repo / e.commit / e.path
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.symlink_to(SHARED / e.folder / e.path)
    return folder


@pytest.fixture(scope="module")
def remote(tmp_path_factory):
    """Base URL of a server holding the solve groups as GitHub's raw files would."""
    srv, url = _serve(_layout(tmp_path_factory.mktemp("remote")))
    yield url
    srv.shutdown()
    srv.server_close()


@pytest.fixture
def fresh(tmp_path, monkeypatch, remote):
    """Empty $PREDGAIT_DATA, empty $PREDGAIT_CACHE, $PREDGAIT_DATA_URL at the local server."""
    env = {"PREDGAIT_DATA": tmp_path / "data", "PREDGAIT_CACHE": tmp_path / "cache"}
    for k, v in env.items():
        v.mkdir()
        monkeypatch.setenv(k, str(v))
    monkeypatch.setenv("PREDGAIT_DATA_URL", remote)
    monkeypatch.setattr(fetch, "RETRIES", 0)
    return env


def _cache_data(env) -> Path:
    return env["PREDGAIT_CACHE"].resolve() / "data"


def test_registry_matches_the_reference_copy():
    """Every registered file is in the reference copy with the registered size and sha256, and the
    predictcpgait group holds every file SubjectFiles reads."""
    entries = fetch.registry()
    assert {e.group for e in entries} == set(fetch.GROUPS)
    for e in entries:
        p = SHARED / e.folder / e.path
        assert p.stat().st_size == e.size and _sha256(p) == e.sha256, e.path
    needed = {p.relative_to(SHARED / "predictcpgait").as_posix()
              for p in SubjectFiles(SHARED / "predictcpgait").all_files().values()}
    assert needed <= {e.path for e in fetch.group_entries("predictcpgait")}
    geometry = fetch.group_entries("predictcpgait-geometry")
    assert len(geometry) == 77 and all(e.path.endswith(".vtp") for e in geometry)


def test_fetch_puts_the_files_in_the_cache_with_their_hashes(fresh):
    lines = []
    out = fetch.fetch_data(log=lines.append)
    cache = _cache_data(fresh)
    assert out == {"predictcpgait": cache / "predictcpgait", "opensim-models": cache / "opensim-models"}
    entries = [e for g in SOLVE_GROUPS for e in fetch.group_entries(g)]
    for e in entries:
        assert _sha256(cache / e.folder / e.path) == e.sha256, e.path
    assert len(lines) == len(entries) + len(SOLVE_GROUPS)           # one line per group and per file
    assert all(any(e.path in ln for ln in lines) for e in entries)
    assert not (cache / "predictcpgait" / "OpenSimModel" / "subject1" / "Geometry").exists()   # optional group
    lines.clear()
    fetch.fetch_data(log=lines.append)                                # all there: nothing fetched, nothing said
    assert lines == []


def test_roots_resolve_to_the_cache_after_a_fetch(fresh, capsys):
    """The lookup's own last step fetches on first use, logs it, then reads from the cache."""
    cache = _cache_data(fresh)
    assert paths.data_root() == fresh["PREDGAIT_DATA"].resolve()
    assert paths.predictcpgait_root() == cache / "predictcpgait"
    assert paths.opensim_models_root() == cache / "opensim-models"
    err = capsys.readouterr().err
    assert "fetching 22 file(s)" in err and "subject1_MRI.osim" in err and "gait10dof18musc.osim" in err
    SubjectFiles.locate().check()
    rel = "opensim-models/Models/Gait10dof18musc/gait10dof18musc.osim"
    assert paths.data_file(rel) == cache / rel and paths.data_file(rel, paths.data_root()) == cache / rel
    assert paths.predictcpgait_root(paths.data_root()) == cache / "predictcpgait"
    assert capsys.readouterr().err == ""                              # second time: from the cache, quietly


def test_an_explicit_root_does_not_fall_back_to_the_cache(fresh, tmp_path):
    other = tmp_path / "elsewhere"
    other.mkdir()
    with pytest.raises(DataError, match="no predictcpgait data here"):
        paths.predictcpgait_root(other)
    assert paths.data_file("opensim-models/x.osim", other) == other.resolve() / "opensim-models" / "x.osim"
    assert not (_cache_data(fresh) / "predictcpgait").exists()


def test_a_tampered_remote_file_is_a_data_error_naming_it(fresh, tmp_path):
    srv_dir = _layout(tmp_path / "tampered", ("opensim-models",))
    bad = next(e for e in fetch.group_entries("opensim-models") if e.path.endswith(".xml"))
    target = srv_dir / bad.repo / bad.commit / bad.path
    text = target.read_bytes()
    target.unlink()                       # a symlink: replace it by an edited copy
    target.write_bytes(text + b"<!-- edited -->\n")
    srv, url = _serve(srv_dir)
    try:
        with pytest.raises(DataError) as e:
            fetch.fetch_data(["opensim-models"], base_url=url, log=None)
    finally:
        srv.shutdown()
        srv.server_close()
    msg = str(e.value)
    assert e.value.file == f"opensim-models/{bad.path}" and "sha256" in msg and "\n" not in msg
    assert not (_cache_data(fresh) / "opensim-models" / bad.path).exists()   # nothing kept


def test_an_unreachable_server_is_a_one_line_data_error(fresh, monkeypatch):
    with socket.socket() as s:            # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setenv("PREDGAIT_DATA_URL", f"http://127.0.0.1:{port}/")
    with pytest.raises(DataError) as e:
        paths.opensim_models_root()
    msg = str(e.value)
    assert "\n" not in msg and e.value.file.startswith("opensim-models/") and "cannot reach 127.0.0.1" in msg
    assert "PREDGAIT_DATA" in msg                                  # says how to use a local copy instead


def test_a_file_missing_on_the_server_names_the_http_status(fresh, remote):
    with pytest.raises(DataError, match="HTTP 404") as e:
        fetch.fetch_data(["opensim-models"], base_url=remote + "nowhere/", log=None)
    assert e.value.file.startswith("opensim-models/")


def test_quick_demo_runs_from_fetched_data(fresh, tmp_path, remote):
    """`predgait simulate` on the quick demo at N = 10 with nothing but the (local) remote: the
    data are fetched, logged, and the solve converges (about 25 s with OpenSim's path sampling)."""
    out = tmp_path / "demo"
    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0"}
    cmd = [sys.executable, "-m", "predgait.cli", "simulate", str(GAIT2D), "--out", str(out), "--quiet",
           "--set", "mesh_intervals=10", "--set", 'guess.kinds=["data"]', "--set", "solver.max_wall_time_s=60"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "fetching 4 file(s)" in proc.stderr and "walk_subject_Kinematics_q.sto" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is True
    cached = _cache_data(fresh) / "opensim-models" / "Models" / "Gait10dof18musc" / "gait10dof18musc.osim"
    assert str(cached) in (out / "scenario.toml").read_text()       # the model was read from the cache
    assert not (_cache_data(fresh) / "predictcpgait").exists()       # the demo needs no predictcpgait data


def test_without_any_local_copy_the_cache_is_the_data_root(fresh, monkeypatch, tmp_path, capsys):
    """No $PREDGAIT_DATA and no ../shared/data (a plain pip install): the data root is the cache's,
    and a cache left incomplete (an interrupted fetch) is completed on next use."""
    monkeypatch.delenv("PREDGAIT_DATA")
    monkeypatch.setattr(paths, "_shared_data", lambda: tmp_path / "no_shared")
    cache = _cache_data(fresh)
    assert paths.data_root() == cache
    assert paths.opensim_models_root() == cache / "opensim-models"
    assert "no local copy of opensim-models/; fetching 4 file(s)" in capsys.readouterr().err
    sto = cache / "opensim-models" / fetch.group_entries("opensim-models")[3].path
    sto.unlink()
    assert paths.data_file("opensim-models/Models/Gait10dof18musc/gait10dof18musc.osim").is_file()
    assert paths.opensim_models_root() == cache / "opensim-models" and sto.is_file()
    err = capsys.readouterr().err
    assert "fetching 1 file(s)" in err and sto.name in err
