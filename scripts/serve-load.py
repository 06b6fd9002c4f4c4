#!/usr/bin/env python3
"""Load clients for `rtqmdp decide --listen` (the figures of docs/robustness.md, "The TCP
server"). Standard library only.

  serve-load.py big HOST PORT PID MIB IDLE_S [CLIENTS]   CLIENTS (3) send one MIB-MiB line each at
      once, read the reply and stay connected; prints the server's VmRSS/VmHWM/Threads
      (/proc/PID/status) before, at the replies and after IDLE_S idle
  serve-load.py normal HOST PORT SECONDS OUT.json        a client asking every 10 ms on one
      connection and one connecting per request every 50 ms (1000 keeper particles); round
      trips to OUT.json
  serve-load.py flood HOST PORT N PROCS                  N connections opened and closed at once
  serve-load.py hold HOST PORT N SECONDS                 N connections held open; counts refusals
  serve-load.py stats OUT.json FROM_S TO_S               percentiles before FROM_S and in [FROM_S, TO_S)
"""
import json
import multiprocessing as mp
import random
import socket
import sys
import threading
import time


def status(pid):
    d = {}
    for l in open("/proc/%d/status" % pid):
        k, _, v = l.partition(":")
        if k in ("VmRSS", "VmHWM", "Threads"):
            d[k] = v.split()[0]
    return "RSS %6.0f MB  HWM %6.0f MB  threads %s" % (
        int(d["VmRSS"]) / 1024, int(d["VmHWM"]) / 1024, d["Threads"])


def big(host, port, pid, mib, idle, nc=3):
    pid, mib, idle, nc = int(pid), float(mib), float(idle), int(nc)
    body, size, i = [], 0, 0
    while size < mib * (1 << 20):
        p = "[%d,%d,180]," % (1500 + i % 97, i % 89 - 44)  # inside the keeper's grid
        body.append(p)
        size += len(p)
        i += 1
    line = ('{"particles": [' + "".join(body)[:-1] + '], "units": "mm-deg"}\n').encode()
    print("line: %.1f MiB, %d particles" % (len(line) / 2**20, i), flush=True)
    print("before:", status(pid), flush=True)
    socks, replies = [], [None] * nc

    def client(k):
        s = socket.create_connection((host, int(port)))
        socks.append(s)
        t = time.time()
        s.sendall(line)
        r = s.makefile("rb").readline()
        replies[k] = (time.time() - t, r[:120])

    ts = [threading.Thread(target=client, args=(k,)) for k in range(nc)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    for r in replies:
        print("reply after %.2f s: %s" % r, flush=True)
    print("replied:", status(pid), flush=True)
    time.sleep(idle)
    print("idle %g s:" % idle, status(pid), flush=True)


def normal(host, port, duration, out):
    port, duration = int(port), float(duration)
    random.seed(1)
    parts = [[1700 + random.gauss(0, 50), random.gauss(0, 50), 180 + random.gauss(0, 5)]
             for _ in range(1000)]
    line = (json.dumps({"particles": parts, "ball": {"r": 1500, "phi": 10},
                        "units": "mm-deg"}) + "\n").encode()
    t0 = time.time()
    res = {"persistent": [], "per_request": []}

    def persistent():
        s = socket.create_connection((host, port))
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        f = s.makefile("rb")
        while time.time() - t0 < duration:
            t = time.time()
            s.sendall(line)
            r = f.readline()
            res["persistent"].append((t - t0, time.time() - t, b'"action"' in r))
            time.sleep(0.01)

    def per_request():
        while time.time() - t0 < duration:
            t = time.time()
            try:
                s = socket.create_connection((host, port), timeout=30)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.sendall(line)
                ok = b'"action"' in s.makefile("rb").readline()
                s.close()
            except OSError:
                ok = False
            res["per_request"].append((t - t0, time.time() - t, ok))
            time.sleep(0.05)

    ts = [threading.Thread(target=persistent), threading.Thread(target=per_request)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    json.dump(res, open(out, "w"))


def _open_close(args):
    host, port, k = args
    ok = err = 0
    for _ in range(k):
        try:
            socket.create_connection((host, port), timeout=10).close()
            ok += 1
        except OSError:
            err += 1
    return ok, err


def flood(host, port, n, procs):
    n, procs = int(n), int(procs)
    t = time.time()
    with mp.Pool(procs) as p:
        r = p.map(_open_close, [(host, int(port), n // procs)] * procs)
    print("flood: %d connected, %d failed, in %.2f s" % (
        sum(a for a, _ in r), sum(b for _, b in r), time.time() - t), flush=True)


def hold(host, port, n, seconds):
    socks, failed, t = [], 0, time.time()
    for _ in range(int(n)):
        try:
            socks.append(socket.create_connection((host, int(port)), timeout=10))
        except OSError:
            failed += 1
    print("hold: %d connected, %d failed in %.2f s" % (len(socks), failed, time.time() - t),
          flush=True)
    time.sleep(1)
    refused = 0
    for s in socks:
        s.setblocking(False)
        try:
            refused += b"busy" in s.recv(4096)
        except OSError:
            pass
    print("hold: %d got the refusal line" % refused, flush=True)
    time.sleep(float(seconds))


def stats(path, f0, f1):
    res, f0, f1 = json.load(open(path)), float(f0), float(f1)

    def pct(v, q):
        v = sorted(v)
        return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")

    for k, rows in res.items():
        for name, sel in [("baseline", lambda t: t < f0), ("flood", lambda t: f0 <= t < f1)]:
            d = [dt * 1e3 for t, dt, ok in rows if sel(t)]
            bad = sum(1 for t, dt, ok in rows if sel(t) and not ok)
            print("%-12s %-8s n=%4d  p50 %8.2f  p90 %8.2f  p99 %8.2f  max %8.2f ms  not decided %d"
                  % (k, name, len(d), pct(d, .5), pct(d, .9), pct(d, .99),
                     max(d) if d else 0, bad))


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in ("big", "normal", "flood", "hold", "stats"):
        sys.exit(__doc__)
    globals()[sys.argv[1]](*sys.argv[2:])
