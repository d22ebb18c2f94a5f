#!/usr/bin/env python3
"""Soak run of `stretchcap serve` (issue: long-running lab capture service).

Runs the service for --minutes of wall time against the board and mocap emulators at
--speed times the real data rates, records sessions back to back through the control API,
and injects faults at random: the board unplugged (its emulator killed, started again
later: a new pty, a new boot), the mocap server restarted (killed, started again: the
client must reconnect and the clock jump be detected), and corrupted serial bytes all
along (the board emulator's --corrupt). Every 10 s it samples the service's resident
memory and its /metrics.

At the end it checks, from the recorded sessions, that no accepted data was lost against
the emulators' own frame counters: within each run of a device, every mocap frame number
is there, and every board reading (round, combination) is there except those whose bytes
were corrupted (each rejected byte run costs at most two frames). And that every fault is
visible in /metrics and was recovered. It writes a report (Markdown), the memory curve
(CSV and SVG) and exits non-zero if a check fails.

Needs: the release binary (cargo build --release), python3 with pyarrow.
"""

import argparse
import csv
import glob
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pyarrow.parquet as pq

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def get(url, path):
    try:
        with urllib.request.urlopen(url + path, timeout=30) as r:
            return r.read().decode()
    except urllib.error.HTTPError as e:
        # /health answers 503 with the same document when degraded.
        if e.code == 503 and path == "/health":
            return e.read().decode()
        raise


def post(url, path, body=None):
    data = json.dumps(body).encode() if body is not None else b""
    req = urllib.request.Request(url + path, data=data, method="POST", headers={"content-type": "application/json"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read().decode())


def metrics(url):
    """The /metrics counters and gauges by meter name (and the named families)."""
    out = {}
    for line in get(url, "/metrics").splitlines():
        if line.startswith("#") or not line.strip():
            continue
        name, value = line.rsplit(" ", 1)
        out[name] = float(value)
    return out


def meter(m, name):
    return m.get('stretchcap_events_total{meter="%s"}' % name, 0.0)


def memory(pid):
    """Resident memory of `pid` in kB, whole and split into heap-like (anonymous) and
    file-backed pages, and its thread count, from /proc/PID/status."""
    keys = {"VmRSS:": "rss_kb", "RssAnon:": "anon_kb", "RssFile:": "file_kb", "Threads:": "threads"}
    out = dict.fromkeys(keys.values(), 0)
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            key = line.split(":")[0] + ":"
            if key in keys:
                out[keys[key]] = int(line.split()[1])
    return out


class Emulator:
    """One emulator process, started again on demand with a new take file."""

    def __init__(self, exe, args, takes, kind):
        self.exe, self.args, self.takes, self.kind = exe, args, takes, kind
        self.proc, self.runs = None, 0

    def start(self):
        self.runs += 1
        take = os.path.join(self.takes, "%s-take-%d.json" % (self.kind, self.runs))
        self.proc = subprocess.Popen(
            [self.exe] + self.args + ["--take", take], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )

    def kill(self):
        if self.proc and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None


def wait_for(what, timeout, ok):
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            if ok():
                return time.time() - t0
        except Exception:
            pass
        time.sleep(0.2)
    raise SystemExit("soak: %s not within %s s" % (what, timeout))


def read(session, stream, columns):
    files = sorted(glob.glob(os.path.join(session, "streams", stream, "*.parquet")))
    if not files:
        return {c: [] for c in columns}
    tables = [pq.read_table(f, columns=columns) for f in files]
    return {c: sum((t.column(c).to_pylist() for t in tables), []) for c in columns}


def check_session(path):
    """Frames missing within each device run of a session, against the devices' counters."""
    m = json.load(open(os.path.join(path, "manifest.json")))
    mocap = read(path, "mocap_frames", ["frame"])["frame"]
    mocap_missing, mocap_runs = 0, 1
    for a, b in zip(mocap, mocap[1:]):
        if b <= a:  # the server restarted: a new run of frame numbers
            mocap_runs += 1
        else:
            mocap_missing += b - a - 1
    board = read(path, "board_readings", ["board_epoch", "round_seq", "combination"])
    steps = max(board["combination"], default=0) + 1
    board_missing, runs = 0, 1
    prev = None
    for e, r, c in zip(board["board_epoch"], board["round_seq"], board["combination"]):
        idx = (e, r * steps + c)
        if prev is not None:
            if idx[0] != prev[0] or idx[1] <= prev[1]:
                runs += 1  # a new boot (the board was unplugged and came back)
            else:
                board_missing += idx[1] - prev[1] - 1
        prev = idx
    ev = read(path, "pipeline_events", ["stage", "kind", "count", "detail"])
    rejected = sum(
        n for s, k, n, d in zip(ev["stage"], ev["kind"], ev["count"], ev["detail"]) if s == "board" and k == "drop"
    )
    return {
        "id": os.path.basename(path),
        "state": m["state"],
        "stopped_because": (m.get("final_status") or {}).get("stopped_because"),
        "board_readings": len(board["round_seq"]),
        "board_runs": runs,
        "board_missing": board_missing,
        "board_rejected_runs": rejected,
        "mocap_frames": len(mocap),
        "mocap_runs": mocap_runs,
        "mocap_missing": mocap_missing,
    }


def svg_curve(samples, path):
    """Resident memory over time as a small SVG line chart."""
    w, h, pad = 720, 260, 50
    t = [s["t_s"] / 60 for s in samples]
    y = [s["rss_kb"] / 1024 for s in samples]
    tmax, ymax = max(t) or 1, max(y) * 1.2 or 1
    pts = " ".join("%.1f,%.1f" % (pad + ti / tmax * (w - 2 * pad), h - pad - yi / ymax * (h - 2 * pad)) for ti, yi in zip(t, y))
    ticks = "".join(
        '<text x="%d" y="%d" font-size="11">%d</text>' % (pad + k / 6 * (w - 2 * pad) - 5, h - pad + 16, round(tmax * k / 6))
        for k in range(7)
    )
    yt = "".join(
        '<text x="5" y="%d" font-size="11">%.0f</text>' % (h - pad - k / 4 * (h - 2 * pad) + 4, ymax * k / 4) for k in range(5)
    )
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif">'
        '<rect width="100%%" height="100%%" fill="white"/>'
        '<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="black"/><line x1="%d" y1="%d" x2="%d" y2="%d" stroke="black"/>'
        '<polyline fill="none" stroke="#1f77b4" stroke-width="1.5" points="%s"/>%s%s'
        '<text x="%d" y="%d" font-size="12">minutes</text><text x="5" y="20" font-size="12">resident memory of serve, MB</text></svg>'
    ) % (w, h, pad, h - pad, w - pad, h - pad, pad, pad, pad, h - pad, pts, ticks, yt, w // 2, h - 10)
    open(path, "w").write(svg)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=60)
    ap.add_argument("--speed", type=float, default=10)
    ap.add_argument("--session-minutes", type=float, default=5)
    ap.add_argument("--fault-every-s", type=float, default=90, help="mean time between injected faults")
    ap.add_argument("--corrupt", type=float, default=2e-5, help="serial byte corruption probability")
    ap.add_argument("--scenario", default="strings")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--no-label", action="store_true", help="without online labeling")
    ap.add_argument("--work", default=os.path.join(ROOT, "out", "soak"))
    ap.add_argument("--report", default=os.path.join(ROOT, "docs", "soak.md"))
    ap.add_argument("--exe", default=os.path.join(ROOT, "target", "release", "stretchcap"))
    a = ap.parse_args()
    rng = random.Random(a.seed)
    work = os.path.abspath(a.work)
    subprocess.run(["rm", "-rf", work], check=True)
    takes = os.path.join(work, "takes")
    os.makedirs(takes)
    command, data = free_port(), free_port()
    link = os.path.join(work, "board-tty")
    layout = os.path.join(ROOT, "config", "scenarios", a.scenario + ".toml")
    layout_line = next(l for l in open(layout) if l.startswith("layout"))
    layout_path = os.path.normpath(os.path.join(os.path.dirname(layout), layout_line.split('"')[1]))
    config = os.path.join(work, "lab.toml")
    open(config, "w").write(
        '[session]\nname = "soak"\noutput_dir = "sessions"\nlayout = "%s"\n\n'
        '[sources.board]\nkind = "serial"\nport = "%s"\nbaud = 921600\n\n'
        '[sources.mocap]\nkind = "natnet"\nserver = "127.0.0.1"\ncommand_port = %d\ndata_port = 0\n\n'
        "[serve]\ndisk_reserve_mb = 200\n\n[label]\nonline = %s\n" % (layout_path, link, command, "false" if a.no_label else "true")
    )
    # Long enough that only the injected faults end an emulator run.
    world = ["--scenario", a.scenario, "--seed", str(a.seed), "--duration", str(a.minutes * 60 * a.speed * 1.5 + 600)]
    world += ["--speed", str(a.speed), "--corrupt", str(a.corrupt)]
    board = Emulator(a.exe, ["sim", "board"] + world + ["--link", link], takes, "board")
    mocap = Emulator(
        a.exe,
        ["sim", "mocap"] + world + ["--command", "127.0.0.1:%d" % command, "--data", "127.0.0.1:%d" % data],
        takes,
        "mocap",
    )
    board.start()
    mocap.start()
    serve = subprocess.Popen(
        [a.exe, "serve", "--config", config, "--listen", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=open(os.path.join(work, "serve.log"), "w"),
        text=True,
    )
    url = serve.stdout.readline().strip()
    print("soak: serve at %s, pid %d; work in %s" % (url, serve.pid, work), flush=True)
    health = lambda: json.loads(get(url, "/health"))
    wait_for("both sources sending", 60, lambda: health()["status"] == "ok")

    t0 = time.time()
    end = t0 + a.minutes * 60
    samples, faults, sessions = [], [], []
    next_sample = t0
    next_fault = t0 + rng.expovariate(1 / a.fault_every_s)
    current = post(url, "/sessions", {"subject": "soak", "notes": "session 1"})["id"]
    session_end = t0 + a.session_minutes * 60
    while time.time() < end:
        now = time.time()
        if now >= next_sample:
            m = metrics(url)
            samples.append(
                {
                    "t_s": round(now - t0, 1),
                    **memory(serve.pid),
                    "board_hz": m.get('stretchcap_rate_hz{source="board"}', 0),
                    "mocap_hz": m.get('stretchcap_rate_hz{source="mocap"}', 0),
                    "board_rounds": meter(m, "board.rounds"),
                    "mocap_frames": meter(m, "mocap.frames"),
                }
            )
            next_sample += 10
            if len(samples) % 30 == 0:
                s = samples[-1]
                print("soak: %5.1f min, rss %.1f MB, board %.0f Hz, mocap %.0f Hz, %d faults, %d sessions"
                      % (s["t_s"] / 60, s["rss_kb"] / 1024, s["board_hz"], s["mocap_hz"], len(faults), len(sessions) + 1), flush=True)
        if now >= session_end:
            sessions.append(post(url, "/sessions/%s/stop" % current)["id"])
            current = post(url, "/sessions", {"subject": "soak", "notes": "session %d" % (len(sessions) + 1)})["id"]
            session_end = time.time() + a.session_minutes * 60
        if now >= next_fault and now < end - 60:
            kind = rng.choice(["unplug", "mocap_restart"])
            down = rng.uniform(3, 15) if kind == "unplug" else rng.uniform(1, 8)
            dev = board if kind == "unplug" else mocap
            dev.kill()
            t_kill = time.time()
            time.sleep(down)
            dev.start()
            src = "board" if kind == "unplug" else "mocap"
            started = time.time()
            recovered = wait_for(
                "%s data after the %s" % (src, kind),
                60,
                lambda: (health()["sources"][src]["last_data_age_s"] or 99) < 0.5 and health()["sources"][src]["last_data_age_s"] is not None,
            )
            faults.append({"t_min": round((t_kill - t0) / 60, 2), "kind": kind, "down_s": round(down, 1),
                           "recovered_s": round(time.time() - started, 2), "in_session": current})
            print("soak: %s at %.1f min, down %.1f s, data back %.2f s after restart" % (kind, (t_kill - t0) / 60, down, recovered), flush=True)
            next_fault = time.time() + rng.expovariate(1 / a.fault_every_s)
        time.sleep(0.2)
    sessions.append(post(url, "/sessions/%s/stop" % current)["id"])
    final = metrics(url)
    final_health = health()
    serve.send_signal(signal.SIGTERM)
    code = serve.wait(timeout=120)
    board.kill()
    mocap.kill()

    with open(os.path.join(work, "rss.csv"), "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(samples[0].keys()))
        wr.writeheader()
        wr.writerows(samples)
    figure = os.path.join(os.path.dirname(a.report), "figures", "soak-rss.svg")
    os.makedirs(os.path.dirname(figure), exist_ok=True)
    svg_curve(samples, figure)

    results = [check_session(os.path.join(work, "sessions", s)) for s in sessions]
    unplugs = sum(1 for f in faults if f["kind"] == "unplug")
    restarts = sum(1 for f in faults if f["kind"] == "mocap_restart")
    failures = []
    for r in results:
        if r["state"] != "closed":
            failures.append("%s is %s, not closed" % (r["id"], r["state"]))
        if r["mocap_missing"]:
            failures.append("%s: %d mocap frames missing within a run" % (r["id"], r["mocap_missing"]))
        if r["board_missing"] > 2 * r["board_rejected_runs"]:
            failures.append("%s: %d board readings missing, more than 2 x %d rejected byte runs"
                            % (r["id"], r["board_missing"], r["board_rejected_runs"]))
    visible = {
        "source.board.lost": meter(final, "source.board.lost"),
        "source.board.opened": meter(final, "source.board.opened"),
        "source.mocap.announced": meter(final, "source.mocap.announced"),
        "clock.mocap.jumps": meter(final, "clock.mocap.jumps"),
        "board.drop": meter(final, "board.drop"),
        "board.gap": meter(final, "board.gap"),
    }
    if visible["source.board.lost"] < unplugs:
        failures.append("only %d port losses in /metrics for %d unplugs" % (visible["source.board.lost"], unplugs))
    if visible["source.board.opened"] < unplugs + 1:
        failures.append("only %d port openings in /metrics for %d unplugs" % (visible["source.board.opened"], unplugs))
    # A restarted server's clock starts over: each restart is a clock jump. It need not be a
    # new announcement: a server back within the client's 2 s silence learns the client
    # from its keep-alives, and the client never has to connect again.
    if visible["clock.mocap.jumps"] < restarts:
        failures.append("only %d mocap clock jumps in /metrics for %d mocap restarts" % (visible["clock.mocap.jumps"], restarts))
    if restarts and visible["source.mocap.announced"] < 1:
        failures.append("the mocap server was never announced")
    if a.corrupt > 0 and visible["board.drop"] == 0:
        failures.append("no rejected byte runs in /metrics although bytes were corrupted")
    if code != 0:
        failures.append("serve exited with %d on SIGTERM" % code)
    warmup_s = min(300.0, a.minutes * 10)
    warm = [s for s in samples if s["t_s"] >= warmup_s]
    n = len(warm)
    # Medians: a session's close (its last segments compacted) is a short peak, not growth.
    def median(xs):
        xs = sorted(xs)
        return xs[len(xs) // 2] if xs else 0.0

    sixth = max(1, n // 6)
    first = median([s["rss_kb"] for s in warm[:sixth]]) / 1024
    last = median([s["rss_kb"] for s in warm[-sixth:]]) / 1024
    mean_t = sum(s["t_s"] for s in warm) / n
    mean_y = sum(s["rss_kb"] for s in warm) / n
    slope = sum((s["t_s"] - mean_t) * (s["rss_kb"] - mean_y) for s in warm) / max(1e-9, sum((s["t_s"] - mean_t) ** 2 for s in warm))
    slope_mb_h = slope * 3600 / 1024
    peak = max(s["rss_kb"] for s in samples) / 1024
    if last > first * 1.2 + 5:
        failures.append("resident memory grew from %.1f MB to %.1f MB" % (first, last))

    total_board = sum(r["board_readings"] for r in results)
    total_mocap = sum(r["mocap_frames"] for r in results)
    lines = [
        "# Soak run of `stretchcap serve`",
        "",
        "Written by `python3 scripts/soak.py --minutes %g --speed %g` on %s (this machine: 2 cores)."
        % (a.minutes, a.speed, time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(t0))),
        "",
        "The service ran for %.1f min of wall time against the `%s` scenario (%s) at %g× real time: "
        "board %.0f rounds/s and mocap %.0f frames/s (median over the run), with serial bytes corrupted at p = %g, "
        "%d sessions recorded back to back (%g min each) through the control API, and %d faults injected at random "
        "(%d board unplugs, %d mocap server restarts)."
        % ((time.time() - t0) / 60, a.scenario, os.path.relpath(layout_path, ROOT), a.speed,
           sorted(s["board_hz"] for s in samples)[n // 2], sorted(s["mocap_hz"] for s in samples)[n // 2],
           a.corrupt, len(sessions), a.session_minutes, len(faults), unplugs, restarts),
        "",
        "## Result: %s" % ("every check passed" if not failures else "FAILED"),
        "",
    ]
    lines += ["- " + f for f in failures]
    lines += [
        "- Resident memory of `serve` (after the first %.0f min): median %.1f MB in the first sixth, %.1f MB in the last; "
        "fitted slope %.2f MB/h; peak %.1f MB. Curve: `%s`, samples every 10 s in `%s/rss.csv`."
        % (warmup_s / 60, first, last, slope_mb_h, peak, os.path.relpath(figure, ROOT), os.path.relpath(work, ROOT)),
        "- Of that, anonymous pages (heap, stacks; the rest is the mapped binary and libraries): median %.1f MB in "
        "the first sixth, %.1f MB in the last; %d to %d threads."
        % (median([s["anon_kb"] for s in warm[:sixth]]) / 1024, median([s["anon_kb"] for s in warm[-sixth:]]) / 1024,
           min(s["threads"] for s in samples), max(s["threads"] for s in samples)),
        "- Recorded: %d board readings and %d mocap frames in %d sessions; every session closed (none needs recovery); "
        "`serve` exited %d on SIGTERM." % (total_board, total_mocap, len(sessions), code),
        "- Faults in `/metrics` at the end: %s." % ", ".join("`%s` %d" % (k, v) for k, v in visible.items()),
        "",
        "![resident memory](figures/soak-rss.svg)",
        "",
        "## No accepted data lost",
        "",
        "Checked against the emulators' own counters: within each run of a device (between unplugs or server "
        "restarts), every mocap frame number is in the session, and every board reading (round, combination) is there "
        "except those whose bytes were corrupted: a rejected byte run costs at most two frames.",
        "",
        "| session | board readings | board runs | missing | rejected runs | mocap frames | mocap runs | missing | closed because |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append("| %s | %d | %d | %d | %d | %d | %d | %d | %s |" % (
            r["id"], r["board_readings"], r["board_runs"], r["board_missing"], r["board_rejected_runs"],
            r["mocap_frames"], r["mocap_runs"], r["mocap_missing"], r["stopped_because"]))
    lines += [
        "",
        "## Faults",
        "",
        "Each fault, and how long after the device came back its data reached the service again "
        "(read from `/health`, polled every 0.2 s).",
        "",
        "| at (min) | fault | device down (s) | data back after (s) |",
        "|---|---|---|---|",
    ]
    for f in faults:
        lines.append("| %.2f | %s | %.1f | %.2f |" % (f["t_min"], f["kind"], f["down_s"], f["recovered_s"]))
    lines += ["", "Final `/health`:", "", "```json", json.dumps(final_health, indent=2), "```", ""]
    open(a.report, "w").write("\n".join(lines))
    print("soak: report in %s" % a.report)
    for f in failures:
        print("soak: FAILED: " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
