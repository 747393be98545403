"""`python -m uavrelay.router --listen tcp/127.0.0.1:7447`: the Zenoh router, opened by our own code."""

from __future__ import annotations

import argparse
import signal
import threading

from uavrelay.bus import DEFAULT_ENDPOINT, open_router
from uavrelay.runtime import setup_logging


def main(argv: list[str] | None = None) -> int:
    """Open a router and keep it until SIGTERM or SIGINT."""
    p = argparse.ArgumentParser(prog="python -m uavrelay.router", description=__doc__)
    p.add_argument("--listen", default=DEFAULT_ENDPOINT, help="endpoint to listen on")
    p.add_argument("--lease-ms", type=int, default=1000)
    args = p.parse_args(argv)
    log = setup_logging("router")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = open_router(args.listen, args.lease_ms)
    log.info("listening on %s", args.listen)
    print("ready", flush=True)
    stop.wait()
    session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
