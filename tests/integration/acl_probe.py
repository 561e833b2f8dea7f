"""Probe a secured router's access-control list from real sessions, key by key.

`python -m tests.integration.acl_probe router --listen EP --zenoh-config world.json5 --run R --out F
--seconds S` is the world's router: it records every put that reaches it on the run's keys (the
payload names the user who sent it) and, every 0.1 s, publishes ``router`` on each key of
KEYS, until S seconds have passed; then it writes {key: [senders]} to F.

`python -m tests.integration.acl_probe client --connect EP --zenoh-config USER.json5 --run R
--user NAME` is one user's session: it subscribes to each key on its own, publishes NAME on each,
and prints one JSON line: the keys on which it received the router's publications.
"""

import argparse
import json
import threading
import time

from fleet.wire.transport import make_config, open_session

#: The keys probed, under fleet/<run>/ (agent 0 is the probing agent's own, agent 1 another's;
#: host h0 carries agents 0 and 1 in the hosts' configuration).
KEYS = (
    "world/config",
    "world/done",
    "world/events",
    "world/snapshot",
    "world/cmdlog",
    "agent/0/sense",
    "agent/0/act",
    "agent/0/report",
    "agent/0/checkpoint",
    "agent/0/qtable",
    "agent/0/qtable/req",
    "agent/1/act",
    "agent/1/report",
    "host/h0/sense",
    "host/h0/act",
    "host/h0/report",
    "monitor/status",
    "mediator/advice",
    "cell/1/1/intent",
    "station/0/call",
    "station/0/award",
    "world/board",
    "mediator/assign",
)


def router(a) -> None:
    got: dict[str, set] = {k: set() for k in KEYS}
    prefix = f"fleet/{a.run}/"
    lock = threading.Lock()

    def heard(sample) -> None:
        key = str(sample.key_expr)[len(prefix) :]
        with lock:
            got.setdefault(key, set()).add(sample.payload.to_bytes().decode(errors="replace"))

    conf = make_config("router", listen=[a.listen], config_file=a.zenoh_config)
    with open_session(conf) as s:
        sub = s.declare_subscriber(f"{prefix}**", heard)
        pubs = [s.declare_publisher(prefix + k) for k in KEYS]
        end = time.monotonic() + a.seconds
        while time.monotonic() < end:
            for p in pubs:
                p.put(b"router")
            time.sleep(0.1)
        sub.undeclare()
    with lock:
        out = {k: sorted(v - {"router"}) for k, v in got.items()}
    with open(a.out, "w") as f:
        json.dump(out, f)


def client(a) -> None:
    prefix = f"fleet/{a.run}/"
    received: set = set()

    def make(key):
        def cb(sample) -> None:
            if sample.payload.to_bytes() == b"router":
                received.add(key)

        return cb

    conf = make_config("client", connect=[a.connect], config_file=a.zenoh_config, connect_timeout=10.0)
    with open_session(conf) as s:
        subs = [s.declare_subscriber(prefix + k, make(k)) for k in KEYS]
        time.sleep(0.5)
        for _ in range(3):
            for k in KEYS:
                s.put(prefix + k, a.user.encode())
            time.sleep(0.2)
        time.sleep(0.8)
        for sub in subs:
            sub.undeclare()
    print(json.dumps({"user": a.user, "received": sorted(received)}))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("role", choices=("router", "client"))
    p.add_argument("--listen")
    p.add_argument("--connect")
    p.add_argument("--zenoh-config", required=True)
    p.add_argument("--run", required=True)
    p.add_argument("--out")
    p.add_argument("--user", default="")
    p.add_argument("--seconds", type=float, default=30.0)
    a = p.parse_args()
    router(a) if a.role == "router" else client(a)


if __name__ == "__main__":
    main()
