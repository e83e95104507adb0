"""A long soak of `hoigen serve`: 2-4 clients for 30 minutes (``--minutes``), memory and latency per
window, hostile requests mixed in; a table, and a verdict on issue 30's bar.

Starts `hoigen serve` as a user does, on a free port of 127.0.0.1 (nothing else is contacted), waits
for its ready line, then runs ``--clients`` threads until the time is up. Each client sends
``POST /generate`` for one short sample on the bundled chair (a 3 m walk, a 1 s hold: about 1-3 s of
generation on a 2-core CPU), each time with a new seed, and every ``--hostile-every``-th request
is a hostile one instead, in turn: a body nested 30,000 deep, a seed of 2**64, a 405, a foreign Host
header, and a client that sends half its body and hangs up. Hostile requests must get a 4xx in the
JSON error shape (the hang-up gets no answer: it must only leave one line in the server's log).

Every ``--window`` seconds a row: requests answered, 503s (the queue was full: the clients outrun
one generation thread by design), errors (anything else: a 5xx, a refused valid request, a hostile
one answered wrongly, a transport error), latency median / p95 / max of the valid requests, and
the server's resident memory (VmRSS) at the window's end. The server's stderr is read throughout:
tracebacks in it count as errors. The verdict (issue 30): no errors, and the memory at the end
within 5 % of its level after the first 5 minutes (after the first sixth of a shorter run).

    python benchmarks/serve_soak.py [--minutes 30] [--clients 3] [--window 60] [--table soak.md]
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from serve_load import free_port, machine, quantiles, rss_mb  # noqa: E402  (the sibling benchmark)

REQUEST = {"object": "chair", "samples": 1, "start": "0.4,3.0,190", "hold_seconds": 1.0}
HOSTILE = ("deep body", "seed 2**64", "405", "foreign Host", "hang-up mid-body")


@dataclass
class Window:
    """The figures of one window of the soak."""

    start: float
    end: float | None = None
    answered: int = 0
    busy: int = 0  # 503: queue full
    hostile: int = 0  # hostile requests answered as they should be
    hang_ups: int = 0  # of them, clients that hung up mid-body
    errors: list[str] = field(default_factory=list)
    latency: list[float] = field(default_factory=list)
    rss: float | None = None

    def row(self, t0: float) -> str:
        lat = "| | |"
        if self.latency:
            med, p95 = quantiles(self.latency)
            lat = f"{med:.2f} | {p95:.2f} | {max(self.latency):.2f} |"
        minute = (self.start - t0) / 60
        return (
            f"| {minute:.1f} | {self.answered} | {self.busy} | {self.hostile} | {len(self.errors)} | {lat} "
            f"{self.rss:.0f} |"
        )


class Soak:
    def __init__(self, base: str, port: int, window_s: float):
        self.base, self.port, self.window_s = base, port, window_s
        self.lock = threading.Lock()
        self.t0 = time.perf_counter()
        self.windows = [Window(self.t0)]

    def current(self) -> Window:
        return self.windows[-1]

    def record(self, **kw) -> None:
        with self.lock:
            w = self.current()
            for k, v in kw.items():
                if k == "error":
                    w.errors.append(v)
                elif k == "latency":
                    w.latency.append(v)
                    w.answered += 1
                else:
                    setattr(w, k, getattr(w, k) + v)

    def valid(self, c: httpx.Client, seed: int) -> None:
        t0 = time.perf_counter()
        try:
            r = c.post("/generate", json={**REQUEST, "seed": seed}, timeout=600)
        except httpx.HTTPError as e:
            self.record(error=f"valid request: {type(e).__name__}")
            return
        if r.status_code == 503:
            self.record(busy=1)
            time.sleep(0.5)
        elif r.status_code != 200:
            self.record(error=f"valid request: HTTP {r.status_code} {r.text[:100]}")
        else:
            self.record(latency=time.perf_counter() - t0)

    def hostile(self, c: httpx.Client, kind: str) -> None:
        try:
            if kind == "hang-up mid-body":
                self._hang_up()
                self.record(hostile=1, hang_ups=1)
                return
            if kind == "deep body":
                r = c.post("/generate", content=b"[" * 30_000 + b"]" * 30_000)
            elif kind == "seed 2**64":
                r = c.post("/generate", json={**REQUEST, "seed": 2**64})
            elif kind == "405":
                r = c.delete("/generate")
            else:
                r = c.get("/info", headers={"host": "rebound.example:80"})
        except httpx.HTTPError as e:
            self.record(error=f"{kind}: {type(e).__name__}")
            return
        try:
            message = r.json()["error"]
        except (ValueError, KeyError, TypeError):
            message = None
        if 400 <= r.status_code < 500 and isinstance(message, str) and "\n" not in message:
            self.record(hostile=1)
        else:
            self.record(error=f"{kind}: HTTP {r.status_code} {r.text[:100]!r}")

    def _hang_up(self) -> None:
        """Half a body, then the connection closed: the server must log one line and go on."""
        with socket.create_connection(("127.0.0.1", self.port), timeout=10) as s:
            s.sendall(
                b"POST /generate HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                b"Content-Length: 400\r\n\r\n" + json.dumps(REQUEST).encode()[:40]
            )
            time.sleep(0.05)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--clients", type=int, default=3, help="2 to 4")
    ap.add_argument("--window", type=float, default=60.0, help="seconds per table row")
    ap.add_argument("--hostile-every", type=int, default=5, help="every N-th request of a client is hostile")
    ap.add_argument("--threads", type=int, default=None, help="the server's torch threads")
    ap.add_argument("--table", type=Path, default=None, help="also write the table (markdown) here")
    args = ap.parse_args()
    if not 2 <= args.clients <= 4:
        ap.error("--clients must be 2 to 4")

    port = free_port()
    cmd = [sys.executable, "-m", "hoigen.cli", "serve", "--port", str(port), "--device", "cpu"]
    cmd += ["--threads", str(args.threads)] if args.threads else []
    header = machine()
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    log: list[str] = []
    try:
        ready = proc.stderr.readline()
        if "ready" not in ready:
            raise SystemExit(f"the server did not start: {ready}{proc.stderr.read()}")
        reader = threading.Thread(target=lambda: log.extend(iter(proc.stderr.readline, "")), daemon=True)
        reader.start()
        base = f"http://127.0.0.1:{port}"
        soak = Soak(base, port, args.window)
        rss0 = rss_mb(proc.pid)
        end = soak.t0 + args.minutes * 60
        stop = threading.Event()

        def client(k: int) -> None:
            with httpx.Client(base_url=base) as c:
                i = 0
                while not stop.is_set():
                    if args.hostile_every and i % args.hostile_every == args.hostile_every - 1:
                        soak.hostile(c, HOSTILE[(i // args.hostile_every + k) % len(HOSTILE)])
                    else:
                        soak.valid(c, 1_000_000 * k + i)
                    i += 1

        workers = [threading.Thread(target=client, args=(k,), daemon=True) for k in range(args.clients)]
        for w in workers:
            w.start()
        while time.perf_counter() < end:
            time.sleep(min(1.0, max(0.0, end - time.perf_counter())))
            if time.perf_counter() - soak.current().start >= args.window or time.perf_counter() >= end:
                with soak.lock:
                    soak.current().rss, soak.current().end = rss_mb(proc.pid), time.perf_counter()
                    if time.perf_counter() < end:
                        soak.windows.append(Window(time.perf_counter()))
        stop.set()
        for w in workers:
            w.join(timeout=660)
        with soak.lock:  # the requests in flight at the end land in the last row
            soak.current().rss, soak.current().end = rss_mb(proc.pid), time.perf_counter()
        if proc.poll() is not None:
            soak.current().errors.append(f"the server exited with {proc.returncode}")
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    time.sleep(0.2)

    tracebacks = sum("Traceback" in line for line in log)
    hang_up_lines = sum("mid-body" in line for line in log)
    hang_ups = sum(w.hang_ups for w in soak.windows)
    other_lines = len([x for x in log if x.strip()]) - hang_up_lines
    lines = [
        f"machine: {header}",
        f"soak: {args.minutes:g} min, {args.clients} clients, every {args.hostile_every}-th request hostile "
        f"({', '.join(HOSTILE)}); valid request {REQUEST} with a new seed each",
        "",
        "| from minute | answered | 503s | hostile refused | errors | median (s) | p95 (s) | max (s) "
        "| RSS (MB) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        *(w.row(soak.t0) for w in soak.windows),
    ]
    errors = [e for w in soak.windows for e in w.errors]
    answered = sum(w.answered for w in soak.windows)
    hostile = sum(w.hostile for w in soak.windows)
    latency = [x for w in soak.windows for x in w.latency]
    # the memory after warm-up: at the end of the window that reaches 5 minutes (a sixth of a shorter run)
    settle = min(5 * 60, args.minutes * 60 / 6)
    first = next(w for w in soak.windows if w.end - soak.t0 >= settle - 1e-6)
    level, final = first.rss, soak.windows[-1].rss
    drift = (final - level) / level * 100
    med, p95 = quantiles(latency) if latency else (float("nan"), float("nan"))
    lines += [
        "",
        f"in all: {answered} generations (median {med:.2f} s, p95 {p95:.2f} s), {hostile} hostile requests "
        f"refused as they should be, {sum(w.busy for w in soak.windows)} 503s, {len(errors)} errors; "
        f"server log: {hang_up_lines} lines for {hang_ups} clients that hung up mid-body, "
        f"{other_lines} other lines, {tracebacks} tracebacks",
        f"memory: {rss0:.0f} MB at start-up, {level:.0f} MB after "
        f"{(first.end - soak.t0) / 60:.1f} min -> {final:.0f} MB at the end ({drift:+.1f} %)",
    ]
    ok = not errors and tracebacks == 0 and hang_up_lines == hang_ups and abs(drift) <= 5.0
    lines.append(
        f"verdict: {'PASS' if ok else 'FAIL'} (no errors, no tracebacks, one log line per hang-up, memory "
        "within 5 %)"
    )
    for e in errors[:10]:
        lines.append(f"  error: {e}")
    for line in [x for x in log if x.strip() and "mid-body" not in x][:10]:
        lines.append(f"  server log: {line.rstrip()[:200]}")
    text = "\n".join(lines)
    print(text)
    if args.table is not None:
        args.table.write_text(text + "\n")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
