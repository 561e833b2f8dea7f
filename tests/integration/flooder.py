"""A flood for the recording test: well-formed reports and checkpoints of agents that are not in
the run, one id each, on the keys a recorder records (``agent/<id>/report``, ``.../checkpoint``).

`python -m tests.integration.flooder --connect EP --run R --ids 90000` prints one JSON line:
how many messages it sent."""

import argparse
import json

from fleet.wire.keys import Keys
from fleet.wire.messages import encode
from fleet.wire.transport import make_config, open_session


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--run", required=True)
    ap.add_argument("--ids", type=int, default=90_000)
    a = ap.parse_args()
    k = Keys(a.run)
    report = encode("report", steps=1, q="ab" * 32, coverage=1, rss=1.0, final=False, rej=0, t=1)
    ck = encode("checkpoint", t=1, approach="cardinal", states=16, q=[0.0] * 64, visits=[0] * 16)
    sent = 0
    with open_session(make_config("client", connect=[a.connect])) as s:
        for aid in range(1000, 1000 + a.ids):
            s.put(k.report(aid), report)
            s.put(k.checkpoint(aid), ck)
            sent += 2
    print(json.dumps({"sent": sent}))


if __name__ == "__main__":
    main()
