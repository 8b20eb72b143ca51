"""Check that HalfTruck.fmu runs on this machine, as the FMI hosts a user would load it into do.

Standard library only (Python 3.8+), so that it also runs as a standalone script on a target
machine whose Python has no packages: ``halftruck export`` copies it beside the FMU as
``check_host.py``::

    python3 check_host.py HalfTruck.fmu          # or: halftruck check-host HalfTruck.fmu

It runs the same 10-s simulation (sine road, 1 ms communication steps) in

* a **C host** (``fmi2_master.c``, compiled with ``cc`` when there is one): no Python in the
  process; the FMU must find and start one itself. Once with this environment, once with a
  clean one (only ``PATH=/usr/bin:/bin``, as ``env -i`` gives);
* a **Python host** without packages (``python3 -I -S``: no site-packages, so no numpy): the
  FMU's binary loaded with ctypes into that interpreter;

and reports for each whether it ran, its exit status (a crash at exit shows here), the time of
the run and its road damage, which must be the same in every host.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent
MASTER_SOURCE = HERE / "fmi2_master.c"
CLEAN_PATH = "/usr/bin:/bin"
#: Outputs compared between hosts, per model identifier (the truck's indices; the road's
#: signals; the controller's coefficients), read at the end of the run on default parameters.
CHECKED = {"HalfTruck": ("road_damage", "ride_rms", "y_s", "max_defl_f"),
           "Road": ("y_rf", "v_rf", "y_rr", "v_rr"),
           "Controller": ("c_sf", "c_sr")}
CHECKED_OUTPUTS = CHECKED["HalfTruck"]


def checked_outputs(md: dict) -> tuple:
    """The outputs a host check reads of the FMU ``md`` describes (its first output when it is
    none of this project's)."""
    found = CHECKED.get(md["model_identifier"])
    if found is None:
        found = tuple(n for n, (kind, _) in md["variables"].items() if kind == "Real")[:1]
    return found


def read_description(unzip_dir: Path) -> dict:
    """GUID, model identifier and value references (name -> (type, vr)) of an extracted FMU."""
    root = ET.parse(str(Path(unzip_dir) / "modelDescription.xml")).getroot()
    variables = {}
    for sv in root.iter("ScalarVariable"):
        kind = next(iter(sv)).tag
        variables[sv.get("name")] = (kind, int(sv.get("valueReference")))
    return {"guid": root.get("guid"),
            "model_identifier": root.find("CoSimulation").get("modelIdentifier"),
            "variables": variables}


def binary_path(unzip_dir: Path, md: dict) -> Path:
    """The linux64 binary of an extracted FMU."""
    return Path(unzip_dir) / "binaries" / "linux64" / f"{md['model_identifier']}.so"


def resource_uri(unzip_dir: Path) -> str:
    """``file:///...`` URI of the resources folder, percent-encoded as FMI hosts do."""
    return (Path(unzip_dir).resolve() / "resources").as_uri()


#: Most bytes an FMU may unpack to here (this project's unpack to about 3 MB). This script
#: runs on hosts with a plain Python, so it keeps its own bound rather than the driver's.
MAX_UNPACKED = 500_000_000


def extract(fmu: Path, target: Path) -> Path:
    """Unzip ``fmu`` into ``target`` (created) and return it; refused before anything is
    written when its entries declare more than :data:`MAX_UNPACKED` bytes (Python's reader
    never inflates an entry past its declared size)."""
    with zipfile.ZipFile(str(fmu)) as z:
        total = sum(info.file_size for info in z.infolist())
        if total > MAX_UNPACKED:
            raise SystemExit(f"{fmu}: unpacks to {total} bytes, more than {MAX_UNPACKED}")
        target.mkdir(parents=True, exist_ok=True)
        z.extractall(str(target))
    return target


# -- the C host -------------------------------------------------------------------------------

def compile_master(out_dir: Path) -> tuple[Path | None, str]:
    """Compile the C master into ``out_dir``; return (path, "") or (None, reason)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        return None, "no C compiler (cc) on PATH"
    exe = Path(out_dir) / "fmi2_master"
    proc = subprocess.run([cc, "-O2", "-std=c99", "-o", str(exe), str(MASTER_SOURCE), "-ldl"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return None, f"compiling fmi2_master.c failed: {proc.stderr.strip()}"
    return exe, ""


def master_commands(md: dict, params: dict | None = None, stop_time: float = 10.0,
                    step: float = 1e-3, outputs=None, logging: bool = True) -> list:
    """fmi2_master commands for one run: instantiate, set ``params``, step, read ``outputs``
    (default :func:`checked_outputs`)."""
    outputs = checked_outputs(md) if outputs is None else outputs
    cmds = ["inst", "0", "1" if logging else "0", "init", "0", repr(stop_time)]
    for name, value in (params or {}).items():
        kind, vr = md["variables"][name]
        cmds += ["real" if kind == "Real" else "int", str(vr), repr(value)]
    cmds += ["exit", "clock", "step", repr(stop_time), repr(step), "clock", "get",
             ",".join(str(md["variables"][n][1]) for n in outputs)]
    return cmds


def run_master(master: Path, unzip_dir: Path, commands, *, env=None, uri: str | None = None,
               timeout: float = 300.0) -> subprocess.CompletedProcess:
    """Run the C master on an extracted FMU with ``commands`` (see ``fmi2_master.c``)."""
    md = read_description(unzip_dir)
    args = [str(master), str(binary_path(unzip_dir, md)), uri or resource_uri(unzip_dir),
            md["guid"], *map(str, commands)]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)


def parse_master(stdout: str) -> dict:
    """The master's output as {"values": [...], "statuses": [...], "seconds": float, "log": [...]}."""
    out = {"values": [], "statuses": [], "clocks": [], "log": [], "inst": []}
    for line in stdout.splitlines():
        word, _, rest = line.partition(" ")
        if word == "values":
            out["values"].append([float("nan") if v.startswith("status=") else float(v)
                                  for v in rest.split()])
        elif word == "clock":
            out["clocks"].append(float(rest))
        elif word == "log:":
            out["log"].append(rest)
        elif word == "inst":
            out["inst"].append(rest)
        elif "status=" in rest:
            out["statuses"].append((word, int(rest.split("status=")[1].split()[0])))
    clocks = out["clocks"]
    out["seconds"] = clocks[1] - clocks[0] if len(clocks) >= 2 else None
    return out


# -- the Python host (ctypes, no packages) ----------------------------------------------------

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p, ctypes.c_char_p)


class _Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ctypes.c_void_p),
                ("freeMemory", ctypes.c_void_p), ("stepFinished", ctypes.c_void_p),
                ("componentEnvironment", ctypes.c_void_p)]


def run_python_host(unzip_dir: Path, params: dict | None = None, stop_time: float = 10.0,
                    step: float = 1e-3, outputs=None) -> dict:
    """Run the FMU's binary through ctypes in this interpreter; return values and timing.

    The FMI logger is variadic; this FMU's binary always calls it with the format ``"%s"``
    and the text as the one extra argument, which on x86-64 arrives like a sixth argument.
    """
    md = read_description(unzip_dir)
    outputs = checked_outputs(md) if outputs is None else outputs
    lib = ctypes.CDLL(str(binary_path(unzip_dir, md)))
    messages = []

    def log(env, name, status, category, fmt, text):
        body = text if fmt == b"%s" else fmt
        messages.append(f"[{status}] {(body or b'').decode('utf-8', 'replace')}")

    logger = LOGGER(log)
    libc = ctypes.CDLL(None)
    callbacks = _Callbacks(logger, ctypes.cast(libc.calloc, ctypes.c_void_p),
                           ctypes.cast(libc.free, ctypes.c_void_p), None, None)
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                    ctypes.c_char_p, ctypes.POINTER(_Callbacks), ctypes.c_int,
                                    ctypes.c_int]
    c = lib.fmi2Instantiate(md["model_identifier"].encode(), 1, md["guid"].encode(),
                            resource_uri(unzip_dir).encode(), ctypes.byref(callbacks), 0, 1)
    if not c:
        return {"ok": False, "messages": messages, "values": None, "seconds": None}
    comp = ctypes.c_void_p(c)
    Real = ctypes.c_double
    statuses = []

    def call(fn, *args):
        statuses.append(getattr(lib, fn)(comp, *args))

    call("fmi2SetupExperiment", 0, Real(0.0), Real(0.0), 1, Real(stop_time))
    call("fmi2EnterInitializationMode")
    for name, value in (params or {}).items():
        kind, vr = md["variables"][name]
        ref = (ctypes.c_uint * 1)(vr)
        if kind == "Real":
            call("fmi2SetReal", ref, ctypes.c_size_t(1), (Real * 1)(value))
        else:
            call("fmi2SetInteger", ref, ctypes.c_size_t(1), (ctypes.c_int * 1)(int(value)))
    call("fmi2ExitInitializationMode")
    n = int(round(stop_time / step))
    t0 = time.perf_counter()
    for k in range(n):
        a, b = k * step, (stop_time if k + 1 == n else (k + 1) * step)
        status = lib.fmi2DoStep(comp, Real(a), Real(b - a), 1)
        if status != 0:
            statuses.append(status)
            break
    seconds = time.perf_counter() - t0
    refs = (ctypes.c_uint * len(outputs))(*(md["variables"][o][1] for o in outputs))
    values = (Real * len(outputs))()
    call("fmi2GetReal", refs, ctypes.c_size_t(len(outputs)), values)
    lib.fmi2FreeInstance(comp)
    return {"ok": all(s == 0 for s in statuses), "messages": messages, "values": list(values),
            "seconds": seconds}


# -- the whole check --------------------------------------------------------------------------

def check_host(fmu: Path, *, stop_time: float = 10.0, python: str | None = None) -> list[dict]:
    """Run every host check on ``fmu``; one dict per host with ok, exit status, time, values."""
    results = []
    with tempfile.TemporaryDirectory(prefix="halftruck_hostcheck_") as tmp:
        unzip = extract(Path(fmu), Path(tmp) / "fmu")
        md = read_description(unzip)
        master, reason = compile_master(Path(tmp))
        envs = [("C host, this environment", dict(os.environ)),
                ("C host, clean environment (PATH=/usr/bin:/bin only)", {"PATH": CLEAN_PATH})]
        for label, env in envs:
            if master is None:
                results.append({"host": label, "ok": None, "detail": f"skipped: {reason}"})
                continue
            proc = run_master(master, unzip, master_commands(md, stop_time=stop_time), env=env)
            out = parse_master(proc.stdout)
            ok = (proc.returncode == 0 and out["inst"] == ["ok"] and out["values"]
                  and all(s == 0 for _, s in out["statuses"]))
            problems = [m for m in out["log"] if "ERROR" in m or "FATAL" in m]
            # The master's own failures (loading the binary, a missing symbol) are on stdout.
            problems += [line for line in proc.stdout.splitlines()
                         if line.startswith(("dlopen failed", "missing symbol"))]
            detail = "; ".join(problems + proc.stderr.strip().splitlines())
            if not ok and not detail:
                detail = (f"no reason given (exit status {proc.returncode}; last output: "
                          f"{(proc.stdout.strip().splitlines() or ['none'])[-1][:200]})")
            results.append({"host": label, "ok": bool(ok), "exit_status": proc.returncode,
                            "seconds": out["seconds"], "outputs": checked_outputs(md),
                            "values": out["values"][0] if out["values"] else None,
                            "backend": _backend(out["log"]), "detail": detail})
        py = python or shutil.which("python3") or sys.executable
        proc = subprocess.run([py, "-I", "-S", str(Path(__file__).resolve()), "--python-host",
                               str(unzip), "--stop-time", repr(stop_time)],
                              capture_output=True, text=True)
        row = {"host": f"Python host without packages ({py} -I -S, ctypes)",
               "exit_status": proc.returncode, "ok": False, "seconds": None, "values": None,
               "outputs": checked_outputs(md),
               "backend": None, "detail": "; ".join(proc.stderr.strip().splitlines()[-3:])}
        for line in proc.stdout.splitlines():
            if line.startswith("result "):
                data = json.loads(line[len("result "):])
                row.update(ok=data["ok"] and proc.returncode == 0, seconds=data["seconds"],
                           values=data["values"], backend=_backend(data["messages"]))
                if not data["ok"]:
                    row["detail"] = "; ".join(data["messages"])
        results.append(row)
    return results


def _backend(messages) -> str | None:
    """The physics backend the FMU logged ("numba" or "python"), if it did."""
    for m in messages:
        if "physics backend: " in m:
            return m.split("physics backend: ", 1)[1]
    return None


def all_passed(results: list[dict]) -> bool:
    """True when no check failed (a skipped check, ``ok is None``, is not a failure)."""
    return all(r["ok"] is not False for r in results)


def format_report(results: list[dict]) -> str:
    """A plain-text table of :func:`check_host` results."""
    lines = []
    reference = next((r["values"] for r in results if r.get("values")), None)
    for r in results:
        if r["ok"] is None:
            state = "SKIP"
        else:
            state = "OK" if r["ok"] else "FAIL"
        text = f"{state:4}  {r['host']}"
        if r.get("seconds") is not None:
            text += f": 10-s run in {r['seconds']:.3f} s"
        if r.get("backend"):
            text += f", physics backend {r['backend']}"
        if r.get("values") and reference:
            same = max(abs(a - b) / max(abs(b), 1e-300) for a, b in zip(r["values"], reference))
            name = (r.get("outputs") or CHECKED_OUTPUTS)[0]
            label = "road damage" if name == "road_damage" else name
            unit = " N^4" if name == "road_damage" else ""
            text += f", {label} {r['values'][0]:.12g}{unit} (max relative difference to the " \
                    f"first host {same:.1e})"
        if r.get("exit_status") not in (None, 0):
            text += f", exit status {r['exit_status']}"
        if r.get("detail") and not r["ok"]:
            text += f"\n      {r['detail']}"
        lines.append(text)
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Check that an FMU of this project (HalfTruck, "
                                     "Road, Controller) runs in a C host and in a Python host "
                                     "without packages on this machine.")
    parser.add_argument("fmu", type=Path, nargs="?", help="the .fmu file")
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--python-host", type=Path, metavar="UNZIP_DIR",
                        help=argparse.SUPPRESS)  # internal: the ctypes run in this interpreter
    args = parser.parse_args(argv)
    if args.python_host is not None:
        print("result " + json.dumps(run_python_host(args.python_host,
                                                     stop_time=args.stop_time)), flush=True)
        return 0
    if args.fmu is None or not args.fmu.is_file():
        print(f"check_host: error: FMU not found: {args.fmu}", file=sys.stderr)
        return 2
    results = check_host(args.fmu, stop_time=args.stop_time)
    print(format_report(results))
    return 0 if all_passed(results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
