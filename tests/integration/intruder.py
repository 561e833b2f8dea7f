"""A client that tries what the access-control list forbids, from its own OS process.

`python -m tests.integration.intruder --connect EP --run R [--zenoh-config F] --act-as 0 [--command stop]
[--token alive/agent/0/host/evil] [--forge-events] [--forge-sense 0]`
publishes an action with an absurdly future tick on agent <act-as>'s act key (which the world
would count as rejected if it reached it), with --command queries the command key, with --token
declares a liveliness token (under the run's prefix) for 2 s, and with --forge-* publishes a
well-formed events message of a new epoch far ahead, or a sense far ahead for an agent.
Prints one JSON line: whether the session opened, and what the command query got back.
"""

import argparse
import json
import time

from fleet.wire.errors import ConfigError
from fleet.wire.keys import Keys
from fleet.wire.messages import encode
from fleet.wire.transport import make_config, open_session


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--run", required=True)
    p.add_argument("--zenoh-config", default=None)
    p.add_argument("--act-as", type=int, action="append", default=[])
    p.add_argument("--command", default=None)
    p.add_argument("--token", action="append", default=[])
    p.add_argument("--forge-events", action="store_true")
    p.add_argument("--forge-sense", type=int, action="append", default=[])
    a = p.parse_args()
    k = Keys(a.run)
    res = {"opened": False, "replies": []}
    try:
        conf = make_config("client", connect=[a.connect], config_file=a.zenoh_config, connect_timeout=3.0)
        with open_session(conf) as s:
            res["opened"] = True
            for aid in a.act_as:
                pub = s.declare_publisher(k.act(aid))
                time.sleep(0.3)
                pub.put(encode("act", t=2**40, a=1))
            if a.command:
                for r in s.get(k.command, payload=encode("command", cmd=a.command), timeout=2.0):
                    res["replies"].append("ok" if r.ok is not None else "err")
            if a.forge_events:
                s.put(
                    k.events,
                    encode(
                        "events",
                        t=2**40,
                        e=7,
                        dec=[0],
                        col=[0],
                        ent=[0],
                        left=[],
                        mv=[0],
                        step=1.0,
                        rw=[1.0],
                        late=0,
                        miss=0,
                        rej=0,
                        obs=1,
                        alive=1,
                    ),
                )
            for aid in a.forge_sense:
                s.put(k.sense(aid), encode("sense", t=2**40, b=[1.0], d=[5.0], f=0, e=7))
            tokens = [s.liveliness().declare_token(f"{k.prefix}/{key}") for key in a.token]
            time.sleep(2.0 if tokens else 0.5)
            for tok in tokens:
                tok.undeclare()
            time.sleep(0.5 if tokens else 0.0)
    except ConfigError as e:
        res["error"] = str(e)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
