"""Viewer load test (issue #20; docs/reliability.md, "Viewer load test").

    PYTHONPATH=src python scripts/viewer_load.py [--minutes 10] [--clients 50] [--out build/viewer_load]

Starts `hybridgi view` on the loopback (the Cornell box at 64x48, one render thread, so the render
thread does not take the machine) and drives it with N concurrent WebSocket clients from one asyncio
process for the given time. Each client reads everything the server sends (frames included), as a page
does, and acts like a person at a page: mostly watching, now and then dragging (orbit messages at 60 Hz
for 0.5-3 s), zooming (bursts of wheel messages) or flying (WASD at 30 Hz); about one client in five
disconnects abruptly now and then (the TCP connection reset, no close frame) and reconnects.

Measured:
- round-trip latency of two probes each client sends every second:
  `reply`: a message the server's event loop answers itself (an unknown type with an id: its error
  reply comes back with that id, through the same rate limit, validator, outbox and sender as every
  message); `control`: a message the render thread answers (a `volume` edit on a scene without a
  volume: refused with the id after the render thread took it between two passes), i.e. how long a
  change waits before it takes effect;
- the server's resident memory (VmRSS), threads and open file descriptors (/proc/PID), every 5 s;
- that disconnects are clean: no traceback or aiohttp error in the server's log, the fd and thread counts
  back where they started once every client has gone, and a clean exit (0) on Ctrl-C.

Writes samples.csv, latency.csv (every probe), server.log and summary.json under --out; prints a summary.
"""
from __future__ import annotations

import argparse
import asyncio
import csv
import json
import os
import random
import re
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import aiohttp

ROOT = Path(__file__).resolve().parent.parent


def proc_stats(pid: int) -> dict:
    d = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM", "Threads"):
                d[k] = int(v.split()[0])
    d["fds"] = len(os.listdir(f"/proc/{pid}/fd"))
    with open("/proc/loadavg") as f:
        d["loadavg"] = float(f.read().split()[0])  # the machine's load: latencies depend on it
    return d


class Stats:
    def __init__(self):
        self.lat = {"reply": [], "control": []}   # (t, seconds)
        self.lost = {"reply": 0, "control": 0}    # probes whose reply never came (connection gone)
        self.sent = 0
        self.frames = 0
        self.frame_bytes = 0
        self.connects = 0
        self.aborts = 0
        self.refused = {}  # error texts other than the probes
        self.closes = {}


async def client(i: int, base: str, token: str, t_end: float, stats: Stats, rng: random.Random, abrupt: bool):
    ws_url = base.replace("http://", "ws://") + "ws?token=" + token
    next_id = i * 10_000_000
    while time.monotonic() < t_end:
        pending: dict[int, tuple[str, float]] = {}
        try:
            async with aiohttp.ClientSession() as s:
                ws = await s.ws_connect(ws_url, max_msg_size=0, heartbeat=None)
                stats.connects += 1

                async def reader():
                    async for m in ws:
                        if m.type == aiohttp.WSMsgType.TEXT:
                            d = json.loads(m.data)
                            if d["type"] == "error":
                                p = pending.pop(d.get("id"), None) if d.get("id") is not None else None
                                if p is not None:
                                    stats.lat[p[0]].append((time.monotonic(), time.monotonic() - p[1]))
                                else:
                                    key = re.sub(r"[-0-9.e]+", "#", d["message"])[:80]
                                    stats.refused[key] = stats.refused.get(key, 0) + 1
                            elif d["type"] == "frame":
                                stats.frames += 1
                        elif m.type == aiohttp.WSMsgType.BINARY:
                            stats.frame_bytes += len(m.data)
                    stats.closes[ws.close_code] = stats.closes.get(ws.close_code, 0) + 1

                rtask = asyncio.create_task(reader())
                # this connection lives until the end, or (abrupt clients) 20-120 s
                life_end = t_end if not abrupt else min(t_end, time.monotonic() + rng.uniform(20, 120))
                next_probe = time.monotonic() + rng.uniform(0, 1)
                while time.monotonic() < life_end and not ws.closed:
                    now = time.monotonic()
                    if now >= next_probe:
                        for kind, msg in (("reply", {"type": "ping"}), ("control", {"type": "volume", "preset": "bone"})):
                            next_id += 1
                            pending[next_id] = (kind, time.monotonic())
                            await ws.send_str(json.dumps({**msg, "id": next_id}))
                            stats.sent += 1
                        next_probe = now + 1.0
                    r = rng.random()
                    if r < 0.02:  # a drag: orbit at 60 Hz for 0.5-3 s
                        for _ in range(int(60 * rng.uniform(0.5, 3))):
                            await ws.send_str(json.dumps({"type": "orbit", "dx": rng.uniform(-0.05, 0.05),
                                                          "dy": rng.uniform(-0.02, 0.02)}))
                            stats.sent += 1
                            await asyncio.sleep(1 / 60)
                    elif r < 0.03:  # a few wheel notches
                        z = rng.choice((-1, 1)) * 0.1
                        for _ in range(rng.randint(3, 12)):
                            await ws.send_str(json.dumps({"type": "zoom", "amount": z}))
                            stats.sent += 1
                            await asyncio.sleep(1 / 60)
                    elif r < 0.035:  # a key held: fly at 30 Hz
                        f = rng.choice((-1, 1))
                        for _ in range(rng.randint(5, 30)):
                            await ws.send_str(json.dumps({"type": "fly", "forward": f, "dt": 1 / 30}))
                            stats.sent += 1
                            await asyncio.sleep(1 / 30)
                    else:
                        await asyncio.sleep(0.1)  # watching
                if abrupt and not ws.closed:
                    sock = ws._conn.transport.get_extra_info("socket") if ws._conn and ws._conn.transport else None
                    if sock is not None:  # reset the connection: no close frame, no FIN
                        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                    if ws._conn and ws._conn.transport:
                        ws._conn.transport.abort()
                    stats.aborts += 1
                else:
                    await ws.close()
                try:
                    await asyncio.wait_for(rtask, 5)
                except (asyncio.TimeoutError, aiohttp.ClientError, ConnectionError):
                    rtask.cancel()
        except (aiohttp.ClientError, ConnectionError, asyncio.TimeoutError) as e:
            stats.closes[type(e).__name__] = stats.closes.get(type(e).__name__, 0) + 1
        for kind, _ in pending.values():
            stats.lost[kind] += 1
        if time.monotonic() < t_end:
            await asyncio.sleep(rng.uniform(0.1, 2.0))  # then reconnect


def pct(xs, q):
    if not xs:
        return None
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q / 100 * len(xs)))]


async def drive(args, base, token, pid, out: Path):
    stats = Stats()
    rng = random.Random(args.seed)
    t0 = time.monotonic()
    t_end = t0 + args.minutes * 60
    samples = []
    idle = proc_stats(pid)
    samples.append({"t": 0.0, "clients": 0, **idle})
    tasks = [asyncio.create_task(client(i, base, token, t_end, stats, random.Random(rng.random()),
                                        abrupt=(i % 5 == 0))) for i in range(args.clients)]

    async def sampler():
        while time.monotonic() < t_end:
            await asyncio.sleep(5)
            s = proc_stats(pid)
            s.update(t=round(time.monotonic() - t0, 1), frames=stats.frames, sent=stats.sent,
                     connects=stats.connects, aborts=stats.aborts)
            samples.append(s)
            if len(samples) % 12 == 0:
                print(f"  {s['t']:6.0f} s  rss {s['VmRSS'] / 1024:6.1f} MiB  threads {s['Threads']}  fds {s['fds']}  "
                      f"frames {stats.frames}  connects {stats.connects}  aborts {stats.aborts}", flush=True)

    smp = asyncio.create_task(sampler())
    await asyncio.gather(*tasks)
    await smp
    await asyncio.sleep(5)  # every client gone: the server should be back to its idle counts
    after = proc_stats(pid)
    return stats, samples, idle, after, time.monotonic() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--out", default=str(ROOT / "build" / "viewer_load"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="64x48", help="render resolution WxH (default 64x48)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    w, h = a.size.split("x")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    log = open(out / "server.log", "w")
    p = subprocess.Popen([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--port", "0", "--device", "cpu",
                          "--width", w, "--height", h, "--threads", "1"], stdout=subprocess.PIPE, stderr=log,
                         text=True, env=env)
    url = None
    for _ in range(20):
        line = p.stdout.readline()
        m = re.search(r"at (http://\S+)", line)
        if m:
            url = m.group(1)
            break
    if url is None:
        p.kill()
        print("hybridgi view printed no URL; see", out / "server.log")
        return 2
    base, token = url.split("?token=")
    print(f"server pid {p.pid} at {base}; {a.clients} clients for {a.minutes:g} min", flush=True)
    try:
        stats, samples, idle, after, wall = asyncio.run(drive(a, base, token, p.pid, out))
    finally:
        p.send_signal(signal.SIGINT)
        try:
            rc = p.wait(120)
        except subprocess.TimeoutExpired:
            p.kill()
            rc = "killed"
        log.close()
    text = (out / "server.log").read_text(errors="replace")
    problems = [ln for ln in text.splitlines() if re.search(r"Traceback|Error handling request|exception was never "
                                                            r"retrieved|ERROR|Exception", ln)]
    with open(out / "samples.csv", "w", newline="") as f:
        keys = sorted({k for s in samples for k in s})
        wr = csv.DictWriter(f, fieldnames=keys)
        wr.writeheader()
        wr.writerows(samples)
    with open(out / "latency.csv", "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["probe", "t", "seconds"])
        for k, v in stats.lat.items():
            wr.writerows([k, round(t, 3), round(x, 6)] for t, x in v)
    lat = {}
    for k, v in stats.lat.items():
        xs = [x for _, x in v]
        lat[k] = {"n": len(xs), "lost": stats.lost[k], **{f"p{q}_ms": (round(pct(xs, q) * 1e3, 1) if xs else None)
                                                          for q in (50, 95, 99)},
                  "max_ms": round(max(xs) * 1e3, 1) if xs else None}
    rss = [s["VmRSS"] / 1024 for s in samples]
    loaded = [s for s in samples if s["t"] >= 60]  # after the first minute (allocator warm-up)
    summary = {
        "clients": a.clients, "minutes": a.minutes, "wall_s": round(wall, 1), "size": a.size,
        "messages_sent": stats.sent, "frames_received": stats.frames, "frame_mib": round(stats.frame_bytes / 2**20, 1),
        "connects": stats.connects, "abrupt_disconnects": stats.aborts, "latency": lat,
        "rss_mib": {"idle": round(rss[0], 1), "min": round(min(rss), 1), "max": round(max(rss), 1),
                    "first_minute_end": round(loaded[0]["VmRSS"] / 1024, 1) if loaded else None,
                    "last": round(rss[-1], 1), "hwm": round(samples[-1].get("VmHWM", 0) / 1024, 1)},
        "threads": {"idle": idle["Threads"], "max": max(s["Threads"] for s in samples), "after": after["Threads"]},
        "loadavg": {"mean": round(sum(s["loadavg"] for s in samples) / len(samples), 2),
                    "max": max(s["loadavg"] for s in samples)}, "cpus": os.cpu_count(),
        "fds": {"idle": idle["fds"], "max": max(s["fds"] for s in samples), "after": after["fds"]},
        "server_log_problems": problems[:20], "server_exit": rc,
        "close_codes": {str(k): v for k, v in stats.closes.items()}, "other_errors": stats.refused,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    clean = not problems and rc == 0 and after["fds"] <= idle["fds"] + 2 and after["Threads"] <= idle["Threads"] + 2
    print("disconnects clean" if clean else "NOT CLEAN (see summary)")
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
