"""``moldfiber sweep``: designs, validation before the first run, the strip's closed-form gate pressure at
every point, serial = Dask, resuming, failures, worker deaths, plots."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from moldfiber.cli import main
from moldfiber.pipeline.case_sweep import load_sweep, run_sweep
from moldfiber.post.sweep_plots import main_effects

from conftest import strip_case_text

ROOT = Path(__file__).resolve().parents[1]
MU, Q, L, W, H = 500.0, 1.0e-6, 0.1, 0.01, 2.0e-3   # the strip case of conftest (m, m^3/s, Pa s)
GRID = """case = "strip.toml"
[grid]
"process.flow_rate" = [5.0e-7, 1.0e-6, 2.0e-6]
"material.viscosity.mu" = [250.0, 500.0]
"""


def _strip(folder, **kw):
    path = folder / "strip.toml"
    path.write_text(strip_case_text(**kw).replace("frames = 3", "frames = 0"))
    return path


def _sweep(folder, text=GRID, **kw):
    _strip(folder, **kw)
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def _table(out, drop=("wall_time_s",)):
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def _closed_form_gate_pressure(out, row):
    """Slit flow 12 mu Q x_f / (W H^3) at the start of the run's last step (its pressure history holds
    each step's start), the front at x_f = Q t / (W H)."""
    q, mu = float(row["process.flow_rate"]), float(row["material.viscosity.mu"])
    t_last = json.loads((out / "runs" / row["id"] / "summary.json").read_text())["time_s"][-1]
    x_f = q * t_last / (W * H)
    return 12 * mu * q * x_f / (W * H**3)


def _check_strip_table(out):
    rows = _table(out)
    assert len(rows) == 6 and all(r["status"] == "complete" for r in rows)
    combos = {(float(r["process.flow_rate"]), float(r["material.viscosity.mu"])) for r in rows}
    assert combos == {(q, mu) for q in (5e-7, 1e-6, 2e-6) for mu in (250.0, 500.0)}
    for r in rows:
        q = float(r["process.flow_rate"])
        assert float(r["fill_time_s"]) == pytest.approx(L * W * H / q, rel=1e-9), r["id"]
        assert float(r["max_pressure_Pa"]) == pytest.approx(_closed_form_gate_pressure(out, r), rel=0.01), r["id"]
        assert r["short_shot"] == "false" and float(r["max_mass_error"]) < 1e-10
    return rows


# ------------------------------------------------------------------ designs and validation


def test_grid_points_and_their_cases(tmp_path):
    s = load_sweep(_sweep(tmp_path))
    assert [p["id"] for p in s.points] == [f"p{k:03d}" for k in range(1, 7)]
    assert s.points[1]["values"] == {"process.flow_rate": 5e-7, "material.viscosity.mu": 500.0}
    case = s.points[1]["case"]
    assert case.process.flow_rate == 5e-7 and case.material.viscosity == {"law": "newtonian", "mu": 500.0}
    assert case.path == (tmp_path / "strip.toml").resolve() and case.mesh.file.is_absolute()
    # nested tables are the same key paths as quoted ones; [fixed] applies to every point
    (tmp_path / "nested.toml").write_text('case = "strip.toml"\n[fixed]\nmesh.params.size = 5.0e-3\n'
                                          '[[points]]\nprocess.flow_rate = 2.0e-6\n'
                                          '[[points]]\nprocess.flow_rate = 3.0e-6\n')
    s = load_sweep(tmp_path / "nested.toml")
    assert [p["case"].process.flow_rate for p in s.points] == [2e-6, 3e-6]
    assert {p["case"].mesh.params["size"] for p in s.points} == {5e-3}


@pytest.mark.parametrize("method", ["lhs", "sobol"])
def test_samples_are_seeded_stratified_and_within_bounds(tmp_path, method):
    text = (f'case = "strip.toml"\n[sample]\nmethod = "{method}"\nn = 8\nseed = 7\n'
            'bounds = { "process.flow_rate" = [5.0e-7, 2.0e-6], "numerics.layers" = [2, 9] }\n')
    _sweep(tmp_path, text)
    a = load_sweep(tmp_path / "sweep.toml")
    b = load_sweep(tmp_path / "sweep.toml")
    q = np.array([p["values"]["process.flow_rate"] for p in a.points])
    layers = [p["values"]["numerics.layers"] for p in a.points]
    assert [p["values"] for p in a.points] == [p["values"] for p in b.points]   # the seed fixes the sample
    assert np.all((q >= 5e-7) & (q <= 2e-6)) and all(isinstance(n, int) and 2 <= n <= 9 for n in layers)
    assert [p["case"].numerics.layers for p in a.points] == layers
    # both are stratified: each of the 8 equal slices of the range holds exactly one point
    slices = np.floor((q - 5e-7) / (1.5e-6 / 8)).astype(int)
    assert sorted(slices) == list(range(8))
    (tmp_path / "sweep.toml").write_text(text.replace("seed = 7", "seed = 8"))
    assert [p["values"] for p in load_sweep(tmp_path / "sweep.toml").points] != [p["values"] for p in a.points]


@pytest.mark.parametrize("text, match", [
    (GRID.replace('"process.flow_rate"', '"process.flowrate"'),
     r"\[grid\]: key 'process.flowrate': 'flowrate' is no key of \[process\]; valid keys: end_time, flow_rate, "),
    (GRID.replace('"process.flow_rate"', '"proces.flow_rate"'), r"'proces' is no table of a case file; valid tables"),
    (GRID.replace('"material.viscosity.mu"', '"material.viscosity.eta"'),
     r"the base case sets no 'eta' in \[material.viscosity\] \(it sets: law, mu\)"),
    (GRID.replace("2.0e-6]", "-2.0e-6]"),
     r"point p005 \(process.flow_rate = -2e-06, material.viscosity.mu = 250\): case file .*strip.toml: "
     r"\[process\] flow_rate must be finite, > 0, got -2e-06"),
    (GRID.replace("[5.0e-7, 1.0e-6, 2.0e-6]", "5.0e-7"), r"\[grid\] 'process.flow_rate' must be a non-empty array"),
    (GRID + '[[points]]\n"process.flow_rate" = 1e-6\n', r"exactly one design: .* \(it gives grid, points\)"),
    ('case = "strip.toml"\n', r"exactly one design"),
    ('case = "nope.toml"\n[grid]\n"process.flow_rate" = [1e-6]\n', r'case = "nope.toml": no case file'),
    ('case = "strip.toml"\n[sample]\nn = 4\nbounds = { "process.flow_rate" = [2e-6, 1e-6] }\n',
     r"\[sample\] bounds 'process.flow_rate' must be \[low, high\].*low < high, got \[2e-06, 1e-06\]"),
    ('case = "strip.toml"\n[sample]\nmethod = "halton"\nn = 4\n', r"\[sample\] method must be one of 'lhs', 'sobol'"),
    ('case = "strip.toml"\n[[points]]\n"process.flow_rate" = 1e-6\n[[points]]\n"numerics.layers" = 3\n',
     r"\[\[points\]\] entry 2 sets numerics.layers; every point must set the same keys"),
    (GRID + '[fixed]\n"process.flow_rate" = 1e-6\n', r"'process.flow_rate' is both varied \(\[grid\]\) and in \[fixed\]"),
    (GRID.replace('"material.viscosity.mu"', '"process"'), r"key 'process' is the table \[process\]; name one"),
    (GRID.replace('"material.viscosity.mu"', '"orientation"'), r"key 'orientation' is the table \[orientation\]"),
    ("retries = -1\n" + GRID, r"retries must be >= 0, got -1"),
])
def test_bad_sweeps_are_one_line_naming_file_point_and_key(tmp_path, text, match, capsys):
    sweep = _sweep(tmp_path, text)
    with pytest.raises(ValueError, match=match) as err:
        load_sweep(sweep)
    assert str(sweep) in str(err.value) and "\n" not in str(err.value)
    # the command line: that line, exit 2, and nothing was run
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    e = capsys.readouterr().err
    assert e.startswith("moldfiber: error: ") and "Traceback" not in e and e.count("\n") == 1
    assert not (tmp_path / "out" / "runs").exists()


# ------------------------------------------------------------------ running


def test_strip_sweep_matches_the_closed_form_gate_pressure(tmp_path, capsys):
    sweep = _sweep(tmp_path)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    out = tmp_path / "out"
    assert "sweep complete: 6 complete, 0 failed, 0 pending of 6 points" in capsys.readouterr().out
    rows = _check_strip_table(out)
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["status"] == "complete" and doc["keys"] == ["process.flow_rate", "material.viscosity.mu"]
    for r, p in zip(rows, doc["points"]):
        assert p["id"] == r["id"] and repr(p["max_pressure_Pa"]) == r["max_pressure_Pa"]
        point = json.loads((out / p["dir"] / "point.json").read_text())
        assert point["values"] == p["values"] and point["attempts"] == 1
    assert {f.name for f in (out / "plots").iterdir()} == {"fill_time_s.png", "max_pressure_Pa.png"}


def test_rerun_resumes_and_a_failing_point_is_recorded(tmp_path):
    sweep = _sweep(tmp_path)
    out = tmp_path / "out"
    run_sweep(sweep, out, progress=False, plots=False)
    first = _table(out)
    stamps = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}
    # as after a kill: one point never started, one cut off while it ran (its marker says running)
    shutil.rmtree(out / "runs" / "p002")
    marker = out / "runs" / "p005" / "run.json"
    marker.write_text(json.dumps({**json.loads(marker.read_text()), "status": "running", "complete": False,
                                  "before": ["point.json"]}))
    s = run_sweep(sweep, out, progress=False, plots=False)
    assert s["status"] == "complete" and _table(out) == first
    now = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}
    assert [k for k in sorted(now) if now[k] != stamps.get(k)] == ["p002", "p005"]
    assert json.loads((out / "runs" / "p005" / "point.json").read_text())["attempts"] == 2
    # a changed sweep file into the same folder is refused (its points are other points) ...
    sweep.write_text(GRID.replace("250.0", "300.0"))
    with pytest.raises(ValueError, match=r"runs/p001 holds another point of a sweep \(it was process.flow_rate = "
                                         r"5e-07, material.viscosity.mu = 250, now .*= 300\).*--overwrite"):
        run_sweep(sweep, out, progress=False, plots=False)
    # ... or, with overwrite, runs afresh; a point that fails at run time is recorded and the sweep goes on
    sweep.write_text(GRID.replace('"material.viscosity.mu" = [250.0, 500.0]', '"mesh.params.size" = [4.0e-3, 0.5]'))
    s = run_sweep(sweep, out, progress=False, plots=False, overwrite=True)
    assert s["status"] == "partial" and s["counts"] == {"complete": 3, "failed": 3, "pending": 0}
    for p in s["points"]:
        assert p["status"] == ("failed" if p["values"]["mesh.params.size"] == 0.5 else "complete")
        if p["status"] == "failed":
            assert "ValueError" in p["error"] and "too coarse" in p["error"] and p["max_pressure_Pa"] is None


def test_main_effects_of_an_additive_response():
    """y = f(x1) + g(x2) + h(x3) on a full grid: the main effect of x1 at each level is f(x1) plus the
    means of g and h over their levels."""
    x1, x2, x3 = np.meshgrid([1.0, 2.0, 4.0], [10.0, 20.0], [0.1, 0.2, 0.3, 0.4], indexing="ij")
    f, g, h = x1**2, np.sqrt(x2), -5 * x3
    y = (f + g + h).ravel()
    for x, own, others in ((x1, f, g.mean() + h.mean()), (x3, h, f.mean() + g.mean())):
        levels, means = main_effects(x.ravel(), y)
        np.testing.assert_allclose(levels, np.unique(x))
        np.testing.assert_allclose(means, [own[x == v][0] + others for v in levels], rtol=1e-12)
    # beyond the level count: quantile bins, the mean of y in each
    x = np.arange(12.0)
    levels, means = main_effects(x, 3 * x, max_levels=3)
    np.testing.assert_allclose(levels, [1.5, 5.5, 9.5])
    np.testing.assert_allclose(means, 3 * levels)


def test_plots_of_three_inputs_and_of_a_sample(tmp_path, rng):
    """The main-effects figure (three inputs) and the colour-scale panels (two sampled inputs) are written;
    a point that is not complete, or an output it lacks, is left out."""
    from moldfiber.post.sweep_plots import write_sweep_plots

    x = rng.uniform(1.0, 2.0, size=(12, 3))
    rows = [{"id": f"p{k:03d}", "a": a, "b": b, "c": c, "status": "complete", "fill_time_s": a + b + c,
             "max_pressure_Pa": a * b * c} for k, (a, b, c) in enumerate(x)]
    rows[0].update(status="failed", fill_time_s=None, max_pressure_Pa=None)
    rows[1]["fill_time_s"] = None   # a short shot
    for keys, folder in ((["a", "b", "c"], tmp_path / "three"), (["a", "b"], tmp_path / "two")):
        paths = write_sweep_plots(folder, rows, keys, [])
        assert sorted(p.name for p in paths) == ["fill_time_s.png", "max_pressure_Pa.png"]
        assert all(p.stat().st_size > 10_000 for p in paths)


def test_reference_rmsd_per_probe_and_a11_spread(tmp_path):
    """A point's own profile as the reference: its RMSD is 0; at twice the flow rate it stays 0 (the kinetics
    are rate-independent and the Newtonian strip's strain the same at every flow rate); another CI moves it."""
    ori = '\n[orientation]\nmodel = "rsc"\nparams = { CI = 0.01, kappa = 0.3 }\n'
    text = 'case = "strip.toml"\n[grid]\n"process.flow_rate" = [1.0e-6, 2.0e-6]\n"orientation.params.CI" = [0.002, 0.05]\n'
    sweep = _sweep(tmp_path, text, output="probes = { mid = [0.05, 0.005] }\n", extra=ori)
    out = tmp_path / "out"
    run_sweep(sweep, out, progress=False)
    (tmp_path / "ref").mkdir()
    shutil.copy(out / "runs" / "p001" / "profile_mid.csv", tmp_path / "ref" / "mid.csv")
    sweep.write_text('reference = "ref"\n' + text)
    s = run_sweep(sweep, out, progress=False)   # resumed: the RMSD is computed from the complete runs
    rows = _table(out)
    rmsd = {(float(r["process.flow_rate"]), float(r["orientation.params.CI"])): float(r["rmsd_mid"]) for r in rows}
    assert rmsd[1e-6, 0.002] == 0.0 and rmsd[2e-6, 0.002] < 1e-8
    assert rmsd[1e-6, 0.05] > 0.05 and rmsd[2e-6, 0.05] == pytest.approx(rmsd[1e-6, 0.05], rel=1e-6)
    assert all(r["rmsd_mean"] == r["rmsd_mid"] for r in rows)
    assert s["points"][0]["rmsd"] == {"mid": 0.0, "mean": 0.0}
    assert {f.name for f in (out / "plots").iterdir()} == {"fill_time_s.png", "max_pressure_Pa.png",
                                                           "rmsd_mean.png", "a11_spread_mid.png"}


# ------------------------------------------------------------------ Dask


def test_two_worker_cluster_and_scheduler_address_give_the_serial_table(tmp_path):
    from moldfiber.pipeline.sweep import Runner

    sweep = _sweep(tmp_path)
    run_sweep(sweep, tmp_path / "serial", progress=False, plots=False)
    with Runner("local", n_workers=2) as r:
        run_sweep(sweep, tmp_path / "local", runner=r, progress=False, plots=False)
        run_sweep(sweep, tmp_path / "address", scheduler=r.client.scheduler.address, progress=False, plots=False)
    serial = _check_strip_table(tmp_path / "serial")
    assert _table(tmp_path / "local") == serial and _table(tmp_path / "address") == serial
    pids = {json.loads(p.read_text())["pid"] for p in (tmp_path / "local").glob("runs/*/point.json")}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2   # run by the workers


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def _wait(cond, timeout, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = cond()
        if v:
            return v
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _complete(out):
    return [p.parent.name for p in out.glob("runs/*/run.json") if json.loads(p.read_text()).get("status") == "complete"]


@pytest.mark.slow
def test_killed_sweep_reruns_only_the_missing_points(tmp_path):
    """Kill the sweep's process after two points; the rerun leaves them alone and ends with the table of an
    uninterrupted sweep."""
    sweep = _sweep(tmp_path, size=1.0e-3, layers=12, steps=40)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "moldfiber", "sweep", str(sweep), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait(lambda: len(_complete(out)) >= 2, 300, "two complete points")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    done = sorted(_complete(out))
    assert len(done) < 6, "the sweep ended before it was killed: make its points slower"
    assert json.loads((out / "sweep.json").read_text())["status"] == "running"   # as the kill left it
    stamps = {p: (out / "runs" / p / "summary.json").stat().st_mtime_ns for p in done}
    r = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=600, check=False)
    assert r.returncode == 0, r.stderr
    assert {p: (out / "runs" / p / "summary.json").stat().st_mtime_ns for p in done} == stamps
    assert all(json.loads((out / "runs" / p / "point.json").read_text())["attempts"] == 1 for p in done)
    run_sweep(sweep, tmp_path / "whole", progress=False, plots=False)
    assert _table(out) == _table(tmp_path / "whole")
    _check_strip_table(out)


def _kill_worker_of(out, pid_id, n_kills, proc):
    """SIGKILL the worker process that runs point ``pid_id`` (its pid is in the run folder's lock), ``n_kills``
    times; return the pids killed."""
    lock = out / "runs" / pid_id / "run.lock"
    killed = []
    for _ in range(n_kills):
        def holder():
            try:
                pid = json.loads(lock.read_text())["pid"]
            except (OSError, ValueError, KeyError):
                return None
            return pid if pid not in killed else None
        pid = _wait(holder, 300, f"a worker running {pid_id}")
        assert proc.poll() is None and pid != proc.pid
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)
    return killed


@pytest.mark.slow
@pytest.mark.parametrize("retries, kills, status", [(1, 1, "complete"), (1, 2, "failed")])
def test_a_killed_worker_is_retried_then_recorded_as_failed(tmp_path, retries, kills, status):
    text = (f'case = "strip.toml"\nretries = {retries}\n[[points]]\n"process.flow_rate" = 1.0e-6\n'
            '[[points]]\n"process.flow_rate" = 2.0e-6\n')
    sweep = _sweep(tmp_path, text, size=1.0e-3, layers=12, steps=40)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "moldfiber", "sweep", str(sweep), "--out", str(out), "--workers", "2",
           "--no-progress", "--no-plots"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        killed = _kill_worker_of(out, "p001", kills, proc)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == (0 if status == "complete" else 3), stderr
    s = json.loads((out / "sweep.json").read_text())
    p1, p2 = s["points"]
    assert p2["status"] == "complete" and p1["status"] == status
    point = json.loads((out / "runs" / "p001" / "point.json").read_text())
    if status == "complete":
        assert point["attempts"] == kills + 1 and point["pid"] not in killed
        assert json.loads((out / "runs" / "p001" / "run.json").read_text())["pid"] not in killed
        assert float(p1["max_pressure_Pa"]) > 0
    else:
        assert point["attempts"] == kills and "KilledWorker" in p1["error"] and "p001 failed" in stdout
