"""Where each service process spends its time in `giveway bench`: py-spy samples every thread
of the prediction, decider and FSM processes while the bench runs, and each sample is put in
one bucket by the innermost frame that names one (logging, validation, receive/decode,
encode/publish, the service's shell, core, the runtime's node code, thread hand-offs, other).

    pip install -e '.[profile]'      # py-spy; attaching to a process needs root (or ptrace rights)
    python benchmarks/profile_services.py --agents 100 --seconds 20 [--out DIR]

Prints one table per agent count: per service, the share of its busy samples (idle threads
left out) in each bucket; "waiting/threads" is time in the thread hand-offs' own code.
DIR keeps py-spy's raw stacks (`<agents>-<service>.txt`) for a flame graph.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

SERVICES = ("prediction", "decider", "fsm")
# (bucket, substrings of a frame "function (file:line)"); a sample goes to the first bucket
# that names its innermost frame, else its next frame outwards, ...
BUCKETS = [
    ("logging", ("giveway/runtime/log.py", "logging/__init__.py")),
    ("validation", ("pydantic", "schemas/v1/", "schemas/v2/", "schemas/v3/")),
    ("receive/decode", ("decode_envelope", "unpackb", "to_bytes", "_admission", "from_wire")),
    ("encode/publish", ("schemas/envelope.py", "packb", "giveway/runtime/publisher.py", "put (")),
    ("service shell (node.py)", ("services/yield_decider/node.py", "services/prediction/node.py",
                                 "services/fsm/node.py")),
    ("core", ("core.py", "vectorised.py", "predictor", "particle", "giveway/geometry.py", "filterpy",
              "services/yield_decider/", "services/prediction/", "services/fsm/machine.py", "services/fsm/states.py",
              "services/fsm/step.py")),
    ("runtime (node, sync)", ("giveway/runtime/",)),
    ("waiting/threads", ("threading.py", "queue.py")),
]


# numpy's own frames count for their caller: a schema's bulk checks are validation, the
# cores' arrays are core
TRANSPARENT = ("numpy",)


def bucket(stack: str) -> str:
    """The bucket of one sampled stack (frames outermost first, ';'-separated)."""
    for frame in reversed(stack.split(";")):
        if any(m in frame for m in TRANSPARENT):
            continue
        for name, marks in BUCKETS:
            if any(m in frame for m in marks):
                return name
    return "other"


def read_raw(path: Path) -> Counter:
    """py-spy's raw output: one ``stack count`` per line."""
    out: Counter = Counter()
    for line in path.read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        if stack and n.isdigit():
            out[bucket(stack)] += int(n)
    return out


def service_pids(parent: int) -> dict[str, int]:
    """The bench's service processes (children running ``giveway <service> serve``)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        words = [w.decode(errors="replace") for w in cmd]
        for name in SERVICES:
            if ppid == parent and name in words and "serve" in words:
                found[name] = int(entry.name)
    return found


def profile(agents: int, seconds: float, out: Path, pyspy: str) -> dict[str, Counter]:
    bench = subprocess.Popen(
        [sys.executable, "-m", "giveway.cli", "bench", "--agents", str(agents), "--seconds", str(seconds)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120.0
        pids: dict[str, int] = {}
        while len(pids) < len(SERVICES) and time.monotonic() < deadline and bench.poll() is None:
            pids = service_pids(bench.pid)
            time.sleep(0.2)
        if len(pids) < len(SERVICES):
            raise SystemExit(f"the bench's services did not all start (found {sorted(pids)})")
        time.sleep(5.0)  # the map and the warm-up: the bench measures after them
        spies = {
            name: subprocess.Popen(
                [pyspy, "record", "--pid", str(pid), "--duration", str(int(seconds * 0.6)), "--rate", "200",
                 "--threads", "--nonblocking", "--format", "raw", "--output", str(out / f"{agents}-{name}.txt")],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            )
            for name, pid in pids.items()
        }
        for name, spy in spies.items():
            _, err = spy.communicate(timeout=seconds * 3 + 60)
            if spy.returncode != 0:
                raise SystemExit(f"py-spy on {name}: {err.decode(errors='replace')[-500:]}")
    finally:
        bench.wait(timeout=600)
    return {name: read_raw(out / f"{agents}-{name}.txt") for name in SERVICES}


def table(agents: int, counts: dict[str, Counter]) -> str:
    names = [b for b, _ in BUCKETS] + ["other"]
    lines = [f"{agents} agents: share of each service's busy samples [%] (py-spy, idle threads left out)",
             "| service | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for service, c in counts.items():
        total = sum(c.values()) or 1
        lines.append(f"| {service} | " + " | ".join(f"{100 * c[n] / total:.1f}" for n in names) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--agents", default="100")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--out", type=Path, help="keep py-spy's raw stacks here")
    args = p.parse_args()
    pyspy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not os.access(pyspy, os.X_OK):
        raise SystemExit("py-spy is not installed: pip install -e '.[profile]'")
    out = args.out or Path(tempfile.mkdtemp(prefix="giveway-profile-"))
    out.mkdir(parents=True, exist_ok=True)
    for n in (int(v) for v in args.agents.split(",")):
        print(table(n, profile(n, args.seconds, out, pyspy)), flush=True)
    print(f"raw stacks: {out}")


if __name__ == "__main__":
    main()
