#!/usr/bin/env python3
"""tests/soak.py: the fault soak. A master, 3 workers (one behind a loopback TCP proxy) and a
queue of jobs on 127.0.0.1; a driver injects faults at moments drawn from a seeded schedule:
SIGKILL of a worker (restarted at once), SIGSTOP of a worker for longer than 3 heartbeats then
SIGCONT, SIGKILL of the master (restarted on the same state file), a worker that joins late, and
a network freeze (the proxy stops forwarding for a few seconds). The queue is topped up to 8
jobs before and after every fault (so that a killed master leaves queued jobs behind, and the
farm has work when a fault ends), then drained. Every job must end done exactly once with every frame
pixel-identical to `stf render` of the same job.

A fault survived when the farm wrote a new frame (by the frames' mtimes) within 60 s after the
fault ended (the master was back, the worker resumed, the network healed); its recovery is that
delay, also printed as a maximum per kind. Each master restart also reports its own time from
start to the first tile result back, and the queued jobs it found in the state file.

usage: tests/soak.py [--faults N] [--seed S] [--bin DIR] [--build DIR] [--keep]
Its last line: soak: F faults, F survived, 0 lost, 0 mismatched, recovery max S s
Exit 0 when every fault survived and nothing was lost or mismatched, 1 otherwise."""
import argparse
import json
import os
import random
import re
import selectors
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

HB_MS = 200                   # the master's heartbeat; liveness is 3 of them
SURVIVE_S = 60.0              # a fault is survived if a frame is written this soon after it
# Small jobs: a frame is a few tiles of a few samples, so a fault lands every few frames.
SCENE = ["--set", "image.width=48", "--set", "image.height=32", "--set", "render.spp=2"]
SPECS = [  # (frames, extra scene options); each job is one of these, with its own output
    ("1-12", ["--set", "render.seed=1"]),
    ("5-14", ["--set", "render.seed=2", "--set", "dynamics.seed=3"]),
    ("1-8", ["--set", "render.seed=3", "--set", "gas.history=2"]),
    ("20-27", ["--set", "render.seed=4"]),
]
# Jobs queued or running when a fault starts and after it ends: some 75 frames, more than the
# farm renders during the longest fault (a 4 s freeze), so that there is work when it ends.
QUEUE_DEPTH = 8
KINDS = ["kill_worker", "stop_worker", "kill_master", "late_join", "net_freeze"]


def log(msg):
    print(f"soak: {msg}", flush=True)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proxy(threading.Thread):
    """Forwards every connection on listen_port to target_port; while frozen it reads nothing,
    so bytes pile up in the kernel's buffers as on a network that stalls."""

    def __init__(self, listen_port, target_port):
        super().__init__(daemon=True)
        self.target = target_port
        self.lsock = socket.socket()
        self.lsock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.lsock.bind(("127.0.0.1", listen_port))
        self.lsock.listen(16)
        self.lsock.setblocking(False)
        self.frozen = threading.Event()
        self.stop = threading.Event()
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.lsock, selectors.EVENT_READ, None)

    def _close_pair(self, a, b):
        for s in (a, b):
            try:
                self.sel.unregister(s)
            except (KeyError, ValueError):
                pass
            s.close()

    def run(self):
        while not self.stop.is_set():
            if self.frozen.is_set():
                time.sleep(0.02)
                continue
            for key, _ in self.sel.select(timeout=0.05):
                if key.data is None:
                    try:
                        client, _ = self.lsock.accept()
                    except OSError:
                        continue
                    up = socket.socket()
                    try:
                        up.connect(("127.0.0.1", self.target))
                    except OSError:
                        client.close()      # the master is down: the worker retries
                        up.close()
                        continue
                    for s in (client, up):
                        s.setblocking(False)
                    self.sel.register(client, selectors.EVENT_READ, up)
                    self.sel.register(up, selectors.EVENT_READ, client)
                    continue
                src, dst = key.fileobj, key.data
                try:
                    data = src.recv(65536)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    data = b""
                if not data:
                    self._close_pair(src, dst)
                    continue
                try:
                    dst.setblocking(True)
                    dst.sendall(data)
                    dst.setblocking(False)
                except OSError:
                    self._close_pair(src, dst)


class Farm:
    def __init__(self, a, tmp):
        self.a = a
        self.tmp = tmp
        self.root = os.path.join(tmp, "root")
        os.makedirs(os.path.join(self.root, "out"))
        self.port = free_port()
        self.pport = free_port()
        self.ep = f"tcp://127.0.0.1:{self.port}"
        self.master = None
        self.nmaster = 0
        self.workers = {}           # name -> Popen
        self.starts = {}            # name -> count
        self.proxy = Proxy(self.pport, self.port)
        self.proxy.start()

    def _logf(self, name):
        return open(os.path.join(self.tmp, name + ".log"), "ab")

    def start_master(self):
        self.nmaster += 1
        cmd = [os.path.join(self.a.bin, "stf-master"), "--bind", self.ep, "--state", "state.db",
               "--out-root", self.root, "--heartbeat-ms", str(HB_MS), "--tile", "16",
               "--keep-jobs", "1000000"]   # the default 1000 would forget jobs the check needs
        self.master_log = os.path.join(self.tmp, f"master{self.nmaster}.log")
        with open(self.master_log, "wb") as f:
            self.master = subprocess.Popen(cmd, cwd=self.root, stdout=f, stderr=subprocess.STDOUT)

    def kill_master(self):
        self.master.send_signal(signal.SIGKILL)
        self.master.wait()

    def start_worker(self, name):
        ep = f"tcp://127.0.0.1:{self.pport}" if name == "w3" else self.ep
        cmd = [os.path.join(self.a.bin, "stf-worker"), "--connect", ep, "--name", name]
        if os.environ.get("SOAK_VERBOSE"):
            cmd.append("--verbose")
        with self._logf(name) as f:
            self.workers[name] = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT)
        self.starts[name] = self.starts.get(name, 0) + 1

    def stf(self, *args, timeout=30):
        cmd = [os.path.join(self.a.bin, "stf")] + list(args)
        try:
            p = subprocess.run(cmd, cwd=self.root, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return 124, "", "timeout"
        return p.returncode, p.stdout, p.stderr

    def status(self):
        """Every job the master knows, by id, or None when it does not answer."""
        rc, out, _ = self.stf("status", "--master", self.ep, "--json", "--timeout", "2")
        if rc != 0:
            return None
        jobs = {}
        for line in out.splitlines():
            line = line.strip()
            if not line:
                continue
            v = json.loads(line)
            for j in v if isinstance(v, list) else v.get("jobs", [v]):
                jobs[j["id"]] = j
        return jobs

    def stop_all(self):
        self.proxy.stop.set()
        procs = list(self.workers.values()) + ([self.master] if self.master else [])
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.send_signal(signal.SIGKILL)
        for p in procs:
            p.wait()


def frame_mtimes(root):
    """The mtime (wall clock) of every frame written, ascending."""
    out = os.path.join(root, "out")
    return sorted(os.stat(os.path.join(out, d, f)).st_mtime for d in os.listdir(out)
                  for f in os.listdir(os.path.join(out, d)) if f.endswith(".exr"))


def frames_written(root):
    n = 0
    out = os.path.join(root, "out")
    for d in os.listdir(out):
        n += sum(1 for f in os.listdir(os.path.join(out, d)) if f.endswith(".exr"))
    return n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--faults", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bin", default="bin")
    ap.add_argument("--build", default=os.environ.get("BUILD", "build/release"))
    ap.add_argument("--gap", type=float, nargs=2, default=[0.8, 2.4],
                    help="seconds between faults: uniform in [MIN, MAX]")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    a = ap.parse_args()
    a.bin = os.path.abspath(a.bin)
    compare = os.path.abspath(os.path.join(a.build, "tests", "soak_compare"))
    for p in ("stf", "stf-master", "stf-worker"):
        if not os.access(os.path.join(a.bin, p), os.X_OK):
            sys.exit(f"soak: {a.bin}/{p} is not built")
    if not os.access(compare, os.X_OK):
        sys.exit(f"soak: {compare} is not built (make tests-build)")

    rng = random.Random(a.seed)
    prio = random.Random(a.seed + 1)    # priorities: apart, since how many jobs get submitted depends on timing
    # Every kind at least once, early; then drawn at random.
    kinds = rng.sample(KINDS, len(KINDS))[: a.faults]
    kinds += [rng.choice(KINDS) for _ in range(a.faults - len(kinds))]
    gaps = [rng.uniform(*a.gap) for _ in kinds]

    tmp = tempfile.mkdtemp(prefix="stf-soak.")
    farm = Farm(a, tmp)
    jobs = {}                    # output folder name -> (id, spec index)
    t0 = time.monotonic()
    t0_wall = time.time()
    last_count = [0]             # frames on disk at the last look, for the progress lines
    restart_tile = []            # seconds from a master's start to its first tile result
    faults = []                  # (kind, end time)
    ok = True

    def watch():
        n = frames_written(farm.root)
        if n > last_count[0]:
            last_count[0] = n

    def submit(k):
        """Submits job k; after a lost reply, finds out from STATUS whether the job got in, so
        that a retry never makes a second job."""
        name = f"job{k:03d}"
        spec = k % len(SPECS)
        frames, extra = SPECS[spec]
        args = ["submit", "--master", farm.ep, "--frames", frames, *SCENE, *extra,
                "--priority", str(prio.randint(0, 2)), "--out", f"out/{name}/f_%04d.exr",
                "--timeout", "3"]
        os.makedirs(os.path.join(farm.root, "out", name), exist_ok=True)
        for _ in range(20):
            rc, out, err = farm.stf(*args)
            m = re.search(r"job=(\d+)", out)
            if rc == 0 and m:
                jobs[name] = (int(m.group(1)), spec)
                return
            st = farm.status()
            if st is not None:
                for j in st.values():
                    if f"/out/{name}/" in j["output"]:
                        jobs[name] = (j["id"], spec)
                        return
            time.sleep(0.5)
        log(f"cannot submit {name}: {err.strip()}")

    def pending():
        st = farm.status()
        if st is None:
            return None
        return sum(1 for j in st.values() if j["state"] in ("queued", "running"))

    def top_up(k):
        """Submits jobs from number k on until QUEUE_DEPTH are queued or running; returns the
        next number."""
        p = pending()
        while p is not None and p < QUEUE_DEPTH:
            submit(k)
            k += 1
            p += 1
        return k

    try:
        farm.start_master()
        for w in ("w1", "w2", "w3"):
            farm.start_worker(w)
        for k in range(4):
            submit(k)
        nextjob = 4
        log(f"{a.faults} faults, seed {a.seed}, master {farm.ep}, w3 through a proxy on "
            f"{farm.pport}, folder {tmp}")
        late = "w4"
        for i, (kind, gap) in enumerate(zip(kinds, gaps)):
            end = time.monotonic() + gap
            while time.monotonic() < end:
                watch()
                time.sleep(0.05)
            # A master killed now has queued jobs besides the running one to bring back.
            nextjob = top_up(nextjob)
            victim = rng.choice(["w1", "w2", "w3"])
            if kind == "kill_worker":
                farm.workers[victim].send_signal(signal.SIGKILL)
                farm.workers[victim].wait()
                farm.start_worker(victim)
            elif kind == "stop_worker":
                farm.workers[victim].send_signal(signal.SIGSTOP)
                time.sleep(3 * HB_MS / 1000 + rng.uniform(0.2, 1.0))
                farm.workers[victim].send_signal(signal.SIGCONT)
            elif kind == "kill_master":
                farm.kill_master()
                farm.start_master()
            elif kind == "late_join":
                w = farm.workers.get(late)
                if w and w.poll() is None:
                    w.send_signal(signal.SIGTERM)   # it leaves (BYE), and joins again later
                    w.wait()
                    time.sleep(rng.uniform(0.2, 1.0))
                farm.start_worker(late)
            elif kind == "net_freeze":
                farm.proxy.frozen.set()
                time.sleep(rng.uniform(2.0, 4.0))
                farm.proxy.frozen.clear()
            faults.append((kind, time.time()))   # wall clock, as the frames' mtimes
            nextjob = top_up(nextjob)   # work for after the fault, even the last one
            if (i + 1) % 10 == 0:
                log(f"{i + 1} faults in {time.monotonic() - t0:.0f} s, {last_count[0]} frames")
        # Drain: every job to its end, bounded.
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            watch()
            st = farm.status()
            if st is not None and all(st.get(j, {}).get("state") in ("done", "failed", "cancelled")
                                      for j, _ in jobs.values()):
                break
            time.sleep(0.25)
        watch()
        final = farm.status() or {}
    finally:
        farm.stop_all()

    carried = 0                  # queued jobs the restarted masters found in the state file
    for n in range(1, farm.nmaster + 1):
        with open(os.path.join(tmp, f"master{n}.log"), errors="replace") as f:
            text = f.read()
        m = re.search(r"first tile result ([0-9.]+) s after the start", text)
        if m and n > 1:
            restart_tile.append(float(m.group(1)))
        q = re.search(r"state state\.db: \d+ job\(s\), (\d+) queued", text)
        if q and n > 1:
            carried += int(q.group(1))

    # Verification: each job once, done, every frame there and identical to stf render's.
    lost = mismatched = 0
    ids = [j for j, _ in jobs.values()]
    if len(set(ids)) != len(ids):
        log("a job id was handed out twice")
        lost += len(ids) - len(set(ids))
    outputs = {}
    for j in final.values():
        outputs.setdefault(j["output"], []).append(j["id"])
    for o, v in outputs.items():
        if len(v) > 1:
            log(f"duplicated job: ids {v} write {o}")
            lost += len(v) - 1
    refdir = os.path.join(tmp, "ref")
    for s, (frames, extra) in enumerate(SPECS):
        if not any(spec == s for _, spec in jobs.values()):
            continue
        subprocess.run([os.path.join(a.bin, "stf"), "render", "--frames", frames, *SCENE, *extra,
                        "--out", os.path.join(refdir, f"s{s}", "f_%04d.exr"), "--quiet"],
                       check=True)
    pairs, expect = [], {}       # every done job's frames against its spec's reference
    for name, (jid, spec) in sorted(jobs.items()):
        first, last = (int(x) for x in SPECS[spec][0].split("-"))
        st = final.get(jid, {}).get("state")
        out = os.path.join(farm.root, "out", name)
        have = sum(1 for f in os.listdir(out) if f.endswith(".exr"))
        if st != "done" or have != last - first + 1:
            log(f"lost: {name} (job {jid}) is {st}, {have} of {last - first + 1} frames")
            lost += 1
            continue
        pairs += [out, os.path.join(refdir, f"s{spec}")]
        expect[out] = (name, jid, have)
    if pairs:
        p = subprocess.run([compare, *pairs], capture_output=True, text=True)
        seen = {}
        for line in p.stdout.splitlines():
            m = re.match(r"compare (.*): (\d+) frames, (\d+) mismatched, (\d+) missing$", line)
            if m:
                seen[m.group(1)] = int(m.group(3)) + int(m.group(4))
        for out, (name, jid, have) in expect.items():
            bad = seen.get(out, have)     # a job the check did not report is all mismatched
            if bad:
                log(f"{name} (job {jid}): {bad} of {have} frames mismatched or unreadable")
            mismatched += bad
        if mismatched:
            log(p.stderr.strip()[:2000])

    # Recovery from the frames' own mtimes, not from when the driver looked: a frame renamed
    # into place while a fault was going on (before its end) does not count for it.
    written = frame_mtimes(farm.root)
    survived, recovery = 0, 0.0
    by_kind = {}
    for kind, end in faults:
        nxt = next((t for t in written if t > end), None)
        if nxt is not None and nxt - end <= SURVIVE_S:
            survived += 1
            recovery = max(recovery, nxt - end)
            by_kind[kind] = max(by_kind.get(kind, 0.0), nxt - end)
        else:
            log(f"fault {kind} at {end - t0_wall:.1f} s: no frame written within {SURVIVE_S:.0f} s")
    kinds_done = {k: sum(1 for f in faults if f[0] == k) for k in KINDS}
    log("recovery max by kind: " + ", ".join(f"{k} {v:.2f} s" for k, v in sorted(by_kind.items())))
    log(f"{len(jobs)} jobs, {last_count[0]} frames in {time.monotonic() - t0:.0f} s; faults: "
        + ", ".join(f"{k} {v}" for k, v in kinds_done.items()))
    if farm.nmaster > 1:
        # A restarted master killed again before any tile came back has no figure.
        line = (f"master restarts: {farm.nmaster - 1}, {carried} queued job(s) found in the "
                f"state file, {len(restart_tile)} with a tile result back")
        if restart_tile:
            line += (f"; start to first tile result: max {max(restart_tile):.3f} s, "
                     f"mean {sum(restart_tile) / len(restart_tile):.3f} s")
        log(line)
    ok = survived == len(faults) and lost == 0 and mismatched == 0 and len(faults) == a.faults
    if not ok or a.keep:
        log(f"logs kept in {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"soak: {len(faults)} faults, {survived} survived, {lost} lost, {mismatched} mismatched, "
          f"recovery max {recovery:.1f} s", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
