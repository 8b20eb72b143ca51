"""The FMU in hosts other than our own Python: a C master with no Python in the process (in a
clean environment, as ``env -i PATH=/usr/bin:/bin`` gives), a Python host without numpy, and
fmpy freeing and re-instantiating in one process."""

import glob
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from halftruck.fmu import host_check as hc

CLEAN = {"PATH": hc.CLEAN_PATH}
OUTPUTS = ("road_damage", "ride_rms", "vdv", "crest_factor", "max_defl_f", "max_defl_r",
           "y_s", "theta", "F_tf", "F_tr")


def run(master, unzip, commands, env=CLEAN, uri=None):
    proc = hc.run_master(master, unzip, commands, env=env, uri=uri)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    return hc.parse_master(proc.stdout), proc


_FMPY_RUNS: dict = {}


def fmpy_reference(runner, params, names=OUTPUTS):
    """Final values of a 10-s run at 1 ms steps through fmpy (each distinct run made once)."""
    key = (tuple(sorted(params.items())), tuple(names))
    if key not in _FMPY_RUNS:
        r = runner.run(params, 10.0, output_interval=1e-3, outputs=names)
        _FMPY_RUNS[key] = [float(r.series[n][-1]) for n in names]
    return _FMPY_RUNS[key]


def test_c_host_in_a_clean_environment_equals_fmpy(master, unzip, md, runner):
    params = {"road": 2, "k1": 1.5e5}
    out, _ = run(master, unzip, hc.master_commands(md, params, outputs=OUTPUTS))
    assert out["inst"] == ["ok"] and all(s == 0 for _, s in out["statuses"])
    expected = fmpy_reference(runner, params)
    np.testing.assert_allclose(out["values"][0], expected, rtol=1e-12, atol=1e-300)
    assert any("physics backend: python" in m for m in out["log"])  # no numpy there


def test_two_instances_in_one_process_keep_their_own_runs(master, unzip, md, runner):
    vr = {n: md["variables"][n][1] for n in ("road", "k1", "road_damage", "y_s")}
    get = f"{vr['road_damage']},{vr['y_s']}"
    cmds = ["inst", "0", "1", "init", "0", "10", "int", vr["road"], "2", "exit",
            "inst", "1", "1", "init", "0", "10", "real", vr["k1"], "2e5", "exit",
            "use", "0", "step", "5", "0.001", "use", "1", "step", "10", "0.001",
            "use", "0", "step", "10", "0.001", "get", get, "use", "1", "get", get,
            "free", "use", "0", "free"]
    out, _ = run(master, unzip, cmds)
    names = ("road_damage", "y_s")
    np.testing.assert_allclose(out["values"][0], fmpy_reference(runner, {"road": 2}, names),
                               rtol=1e-12)
    np.testing.assert_allclose(out["values"][1], fmpy_reference(runner, {"k1": 2e5}, names),
                               rtol=1e-12)


@pytest.mark.parametrize("unload", [False, True])
def test_free_and_instantiate_again_three_times(master, unzip, md, unload):
    one = hc.master_commands(md, {"road": 2}, stop_time=2.0)
    cmds = []
    for _ in range(3):
        cmds += one + ["free"] + (["dlclose", "dlopen"] if unload else [])
    out, _ = run(master, unzip, cmds)
    assert out["inst"] == ["ok"] * 3
    assert out["values"][0] == out["values"][1] == out["values"][2]


def test_free_right_after_instantiate_or_reset(master, unzip, md):
    """Freeing with a message still queued in pythonfmu (none delivered yet) must not crash."""
    out, _ = run(master, unzip, ["inst", "0", "1", "free", "inst", "0", "0", "free",
                                 "inst", "0", "1", "reset", "free",
                                 "inst", "0", "1", "init", "0", "1", "reset", "reset", "free"])
    assert out["inst"] == ["ok"] * 4


def test_exit_without_free_or_after_dlclose_is_clean(master, unzip, md):
    base = hc.master_commands(md, stop_time=0.5)
    run(master, unzip, base)                          # no fmi2FreeInstance at all
    run(master, unzip, base + ["free", "dlclose"])    # freed and unloaded
    run(master, unzip, base + ["dlclose"])            # unloaded with a live instance


def test_invalid_parameter_is_fmi2error_with_reason_and_reset_recovers(master, unzip, md):
    k1 = md["variables"]["k1"][1]
    rd = md["variables"]["road_damage"][1]
    cmds = ["inst", "0", "1", "init", "0", "1", "real", k1, "-1", "exit",
            "reset", "init", "0", "1", "exit", "step", "1", "0.001", "get", rd]
    out, _ = run(master, unzip, cmds)
    assert out["statuses"][1] == ("real", 3)          # fmi2Error
    assert any("k1 = -1.0 is outside the allowed range [0, inf) N/m" in m for m in out["log"])
    assert out["statuses"][-2:] == [("exit", 0), ("step", 0)]
    assert out["values"][0][0] > 0.0


def test_reason_reaches_stderr_when_logging_is_off(master, unzip, md):
    k1 = md["variables"]["k1"][1]
    out, proc = run(master, unzip, ["inst", "0", "0", "init", "0", "1", "real", k1, "-1"])
    assert ("real", 3) in out["statuses"] and not out["log"]
    assert "ERROR: k1 = -1.0 is outside the allowed range" in proc.stderr


@pytest.mark.parametrize("form", ["file:///{p}", "file:/{p}", "file://localhost/{p}",
                                  "file:///{p}/", "file://LOCALHOST/{p}/"])
def test_every_resource_uri_form(master, unzip, md, form):
    path = str((unzip / "resources").resolve()).lstrip("/")
    out, _ = run(master, unzip, hc.master_commands(md, stop_time=0.5),
                 uri=form.format(p=path))
    assert out["inst"] == ["ok"] and out["values"]


def test_percent_encoded_folder_names(master, fmu_path, md, tmp_path):
    unzip = hc.extract(fmu_path, tmp_path / "a b+c#d%e é ü" / "fmu")
    uri = hc.resource_uri(unzip)  # as fmpy writes it: pathlib's as_uri()
    assert all(code in uri for code in ("%20", "%2B", "%23", "%25", "%C3%A9"))
    out, _ = run(master, unzip, hc.master_commands(md, stop_time=0.5), uri=uri)
    assert out["inst"] == ["ok"] and out["values"]
    # '+' and non-ASCII may also stand unencoded, and hex digits in lower case
    from urllib.parse import quote

    loose = "file://" + quote(str((unzip / "resources").resolve()), safe="/+é ü").lower()
    out, _ = run(master, unzip, hc.master_commands(md, stop_time=0.5), uri=loose)
    assert out["inst"] == ["ok"]


def test_bad_uri_or_missing_python_is_null_with_one_clear_message(master, unzip, md):
    out, proc = run(master, unzip, ["inst", "0", "0"], uri="file:///nonexistent/resources")
    assert out["inst"] == ["NULL"] and "does not exist" in proc.stderr
    out, proc = run(master, unzip, ["inst", "0", "0"], env={"PATH": "/nonexistent"})
    assert out["inst"] == ["NULL"]
    assert "no Python found" in proc.stderr and "HALFTRUCK_PYTHON" in proc.stderr
    out, _ = run(master, unzip, ["inst", "0", "1"], env={"PATH": "/nonexistent"})
    assert out["inst"] == ["NULL"] and any("HALFTRUCK_LIBPYTHON" in m for m in out["log"])
    out, proc = run(master, unzip, ["inst", "0", "0"],
                    env={**CLEAN, "HALFTRUCK_PYTHON": "/nonexistent/python3"})
    assert out["inst"] == ["NULL"] and "is not an executable file" in proc.stderr


def _other_pythons():
    found = {}
    for pattern in ("/usr/bin/python3.1[0-9]", "/usr/local/bin/python3.1[0-9]",
                    os.path.expanduser("~/.pyenv/versions/3.1[0-9]*/bin/python3")):
        for exe in sorted(glob.glob(pattern)):
            proc = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                                  capture_output=True, text=True)
            if proc.returncode == 0:
                found.setdefault(proc.stdout.strip(), exe)
    return sorted(found.items())


@pytest.mark.parametrize("version,python", _other_pythons() or [("none", None)])
def test_c_host_with_each_python_version(master, unzip, md, runner, version, python):
    if python is None:
        pytest.skip("no Python 3.10+ executables found besides the default")
    out, _ = run(master, unzip, hc.master_commands(md, stop_time=10.0),
                 env={**CLEAN, "HALFTRUCK_PYTHON": python})
    assert out["inst"] == ["ok"], (version, out)
    np.testing.assert_allclose(out["values"][0], fmpy_reference(runner, {}, hc.CHECKED_OUTPUTS),
                               rtol=1e-12)
    assert any(f"(Python {version}." in m for m in out["log"])


def test_python_host_without_numpy(unzip, runner):
    """The binary loaded by ctypes into ``python -I -S``: the host's interpreter, no packages."""
    proc = subprocess.run([sys.executable, "-I", "-S", hc.__file__, "--python-host", str(unzip)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    import json

    data = json.loads(proc.stdout.split("result ", 1)[1])
    assert data["ok"], data["messages"]
    assert any("physics backend: python" in m for m in data["messages"])
    np.testing.assert_allclose(data["values"], fmpy_reference(runner, {}, hc.CHECKED_OUTPUTS),
                               rtol=1e-12)


def test_fmpy_free_and_instantiate_again_in_one_process(fmu_path, shim):
    code = ("import sys; from fmpy import simulate_fmu\n"
            "for i in range(3):\n"
            "    r = simulate_fmu(sys.argv[1], stop_time=2.0, output_interval=0.01,"
            " start_values={'road': 2}, output=['road_damage'])\n"
            "    print(repr(float(r['road_damage'][-1])))\n")
    proc = subprocess.run([sys.executable, "-c", code, str(fmu_path)], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    values = proc.stdout.split()
    assert len(values) == 3 and len(set(values)) == 1


def test_runner_close_frees_and_a_new_runner_instantiates(fmu_path, cache_dir):
    from halftruck.fmu.runner import FmuRunner

    results = []
    for _ in range(3):
        with FmuRunner(fmu_path, cache_dir=cache_dir) as r:
            results.append(r.run({"road": 2}, 1.0).indices)
    assert results[0] == results[1] == results[2]


def test_cli_with_a_home_and_cache_folder_full_of_special_characters(fmu_path, tmp_path,
                                                                      shim):
    home = tmp_path / "ho me+x#y é"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "HALFTRUCK_CACHE_DIR"}
    env["HOME"] = str(home)
    proc = subprocess.run([sys.executable, "-m", "halftruck", "simulate", "--fmu", str(fmu_path),
                           "--road", "bump", "--duration", "1", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (home / ".cache" / "halftruck" / "fmu").is_dir()
    assert "road_damage" in proc.stdout


def _fake_python(tmp_path, version, library):
    """An executable that answers the FMU's probe like a Python would, with chosen facts."""
    folder = tmp_path / f"fake-{version}"
    folder.mkdir()
    exe = folder / "python3"
    exe.write_text(f"#!/bin/sh\nprintf '%s\\n' {version} {exe} {library}\n")
    exe.chmod(0o755)
    return str(exe)


def test_every_failure_in_hosting_md_is_what_the_fmu_says(master, unzip, md, tmp_path):
    """Provoke each failure HOSTING.md lists and find its quoted fragment in the real message."""
    from halftruck.fmu.export import FAILURES

    real_lib = subprocess.run(
        ["/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable, "-c",
         "import sysconfig as s, os; print(os.path.join(s.get_config_var('LIBDIR'),"
         " s.get_config_var('INSTSONAME')))"], capture_output=True, text=True).stdout.strip()
    k1 = md["variables"]["k1"][1]
    resources = str((unzip / "resources").resolve())
    provoke = {
        "no Python found": dict(env={"PATH": "/nonexistent"}),
        "but its shared library": dict(env={**CLEAN, "HALFTRUCK_PYTHON": _fake_python(
            tmp_path, "3.11", "/nonexistent/libpython3.11.so.1.0")}),
        "is not an executable file": dict(env={**CLEAN, "HALFTRUCK_PYTHON": "/no/python3"}),
        "they must be the same Python": dict(env={**CLEAN, "HALFTRUCK_LIBPYTHON": real_lib,
                                                  "HALFTRUCK_PYTHON": _fake_python(
                                                      tmp_path, "3.99", real_lib)}),
        "does not exist": dict(uri="file:///nonexistent/resources"),
        "names a remote host": dict(uri=f"file://example.org{resources}"),
        "does not match this binary's": dict(guid="{00000000-0000-0000-0000-000000000000}"),
        "is outside the allowed range": dict(cmds=["init", "0", "1", "real", str(k1), "-1"]),
    }
    for failure in FAILURES:
        key = next(k for k in provoke if k in failure.message)
        how = provoke[key]
        args = [str(master), str(hc.binary_path(unzip, md)), how.get("uri", hc.resource_uri(unzip)),
                how.get("guid", md["guid"]), "inst", "0", "0", *how.get("cmds", [])]
        proc = subprocess.run(args, capture_output=True, text=True, env=how.get("env", CLEAN))
        assert proc.returncode == 0, proc.stderr
        assert failure.message in proc.stderr, (failure.situation, proc.stderr)


def test_export_writes_the_fmu_hosting_notes_the_check_and_the_ssp(tmp_path, shim, capsys):
    import zipfile

    from halftruck.cli import main
    from halftruck.cosim.ssp import validate

    pytest.importorskip("libcosimpy")
    if hc.compile_master(tmp_path)[0] is None:
        pytest.skip("no C compiler: export refuses an FMU without its shim")
    out = tmp_path / "export"
    assert main(["export", "--out", str(out), "--ssp", "--controller",
                 "G_gnd_f=5000,G_gnd_r=5000", "--stop", "2"]) == 0
    text = (out / "HOSTING.md").read_text()
    assert "HALFTRUCK_PYTHON" in text and "C host, clean environment" in text
    printed = capsys.readouterr().out
    assert "SSP 1.0 schema ok" in printed
    for host in ("python", "c", "libcosim"):  # each host ran the three-FMU system
        assert f"  {host:9s} ok: road damage" in printed, printed
    assert validate(out / "HalfTruck.ssp") == []
    with zipfile.ZipFile(out / "HalfTruck.ssp") as z:
        assert {"resources/HalfTruck.fmu", "resources/Road.fmu", "resources/Controller.fmu",
                "resources/Controller.ssv"} <= set(z.namelist())
        (tmp_path / "Road.fmu").write_bytes(z.read("resources/Road.fmu"))
    # the shipped check runs standalone, with nothing but the standard library, on every FMU
    for fmu in (out / "HalfTruck.fmu", tmp_path / "Road.fmu"):
        proc = subprocess.run([sys.executable, "-I", "-S", str(out / "check_host.py"),
                               str(fmu)], capture_output=True, text=True, cwd=out)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert proc.stdout.count("OK ") == 3


def test_no_invalid_memory_access_at_exit_under_valgrind(master, unzip, md):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    cmds = (hc.master_commands(md, stop_time=0.05) + ["free", "dlclose", "dlopen"]
            + hc.master_commands(md, stop_time=0.05))  # and exit with a live instance
    args = [valgrind, "--error-exitcode=97", "--quiet", str(master),
            str(hc.binary_path(unzip, md)), hc.resource_uri(unzip), md["guid"], *cmds]
    proc = subprocess.run(args, capture_output=True, text=True, env=CLEAN, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Invalid read" not in proc.stderr and "Invalid free" not in proc.stderr
