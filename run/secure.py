"""`fleet secure-config`: Zenoh configurations that let only the fleet in, for N agents.

Zenoh's own mechanisms, nothing of ours on the wire: user/password authentication (every
session proves a user; the world's router checks it against a dictionary file), optional
TLS (a private CA and a server certificate with ``CA:FALSE``, made with openssl), and an
access-control list on the router, deny by default, in which

- agent i's user may publish and declare only under ``fleet/<run>/agent/<i>/`` (its act,
  report and Q-table keys) and its own liveliness token, subscribe to the world's ``done``
  and ask for ``config``; it may not publish another agent's act, nor query the command key;
  it may publish and listen on the run's ``cell/`` keys (negotiation's intents) and hear the
  pickup stations' ``station/<k>/call`` and ``award`` (a scenario's contract net);
- the monitor's user may read everything of the run and query the command key (the
  dashboard's buttons), but publish no tick message (sense, act, events, done);
- the operator's user (``fleet status``, ``fleet command``, ``fleet run``'s supervisor) may
  query the run's queryables;
- the mediator's user (``fleet mediator``) may watch the world's snapshots and alone publish
  on ``mediator/``; every learner may hear its advice;
- with ``--agents-per-host K``, learner host ``h<first>`` (user ``host-h<first>``) may use
  only its ``host/<hid>/`` keys (its scans, actions and reports) and the Q-table, checkpoint
  and token keys of its own agents.

Each file is a full Zenoh configuration for ``--zenoh-config``; the endpoints go on the
command line as usual. Files with secrets are created with mode 0600, in a directory of mode 0700.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
from pathlib import Path

from fleet.wire.errors import ConfigError
from fleet.wire.keys import check_run_id

__all__ = [
    "ALL_MESSAGES",
    "DECLARATIONS",
    "acl",
    "carriers",
    "write_secure_config",
]

#: The message kinds of Zenoh 1.x's access control.
ALL_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]
DECLARATIONS = [
    "declare_subscriber",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
]


def _rule(
    rid: str, messages: list[str], flows: list[str], keys: list[str], permission: str = "allow"
) -> dict:
    return {"id": rid, "permission": permission, "flows": flows, "messages": messages, "key_exprs": keys}


def _hear(rid: str, keys: list[str]) -> list[dict]:
    """Rules that let a user subscribe to ``keys`` and receive what is published there, and
    nothing more: the subscriber's declaration goes into the router (ingress), the puts come
    out of it (egress). A put *into* the router on those keys stays denied."""
    return [
        _rule(rid, ["declare_subscriber"], ["ingress"], keys),
        _rule(f"{rid}-receive", ["put"], ["egress"], keys),
    ]


def _with_receive(rule_ids: list[str], rules: list[dict]) -> list[str]:
    """A policy's rules, each ``_hear`` rule with its receiving half."""
    known = {r["id"] for r in rules}
    return [x for rid in rule_ids for x in (rid, f"{rid}-receive") if x == rid or x in known]


def acl(run: str, n_agents: int, per_host: int = 0) -> dict:
    """The router's access_control section for agents 0..n_agents-1 (each its own user, or,
    with ``per_host`` K, learner hosts of K agents, as `fleet run --agents-per-process K`
    names them), a monitor and an operator."""
    p = f"fleet/{run}"
    rules = [
        # everyone authenticated may learn what is declared (so clients route their puts) ...
        _rule("hear-declarations", DECLARATIONS, ["egress"], [f"{p}/**"]),
        # ... and receive the world's configuration and its end, and watch its token (a learner
        # takes a restarted world's ticks only once the old one's token went)
        _rule("hear-world", ["put", "reply"], ["egress"], [f"{p}/world/config", f"{p}/world/done"]),
        _rule(
            "ask-world",
            ["declare_subscriber", "query"],
            ["ingress"],
            [f"{p}/world/config", f"{p}/world/done"],
        ),
        _rule(
            "watch-world",
            ["declare_liveliness_subscriber", "liveliness_query"],
            ["ingress"],
            [f"{p}/alive/world"],
        ),
        # the monitor and the operator read the whole run and use its queryables
        _rule(
            "read-run",
            [
                "declare_subscriber",
                "declare_liveliness_subscriber",
                "liveliness_query",
                "query",
                "put",
                "reply",
            ],
            ["egress"],
            [f"{p}/**"],
        ),
        _rule(
            "subscribe-run",
            ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"],
            ["ingress"],
            [f"{p}/**"],
        ),
        _rule(
            "monitor-own",
            ALL_MESSAGES,
            ["ingress", "egress"],
            [f"{p}/monitor/**", f"{p}/alive/monitor", f"{p}/agent/*/qtable/req"],
        ),
        # the mediator (fleet mediator) watches the snapshots and the bags' board, and alone may
        # speak on mediator/ (its advice, its assignments); every learner may hear its advice
        *_hear("mediator-watch", [f"{p}/world/snapshot", f"{p}/world/board"]),
        _rule(
            "mediator-own", ALL_MESSAGES, ["ingress", "egress"], [f"{p}/mediator/**", f"{p}/alive/mediator"]
        ),
        *_hear("hear-advice", [f"{p}/mediator/advice"]),
        # a scenario's carts hear the pickup stations' calls and awards (the world's: the
        # contract net, docs/protocol.md); they answer on their own act
        *_hear("hear-stations", [f"{p}/station/*/call", f"{p}/station/*/award"]),
    ]
    subjects = [
        {"id": "monitor", "usernames": ["monitor"]},
        {"id": "operator", "usernames": ["operator"]},
        {"id": "mediator", "usernames": ["mediator"]},
    ]
    policies = [
        {
            "rules": [
                "hear-declarations",
                "hear-world",
                "ask-world",
                "watch-world",
                "read-run",
                "subscribe-run",
                "monitor-own",
            ],
            "subjects": ["monitor"],
        },
        {
            "rules": ["hear-declarations", "hear-world", "ask-world", "read-run", "subscribe-run"],
            "subjects": ["operator"],
        },
        {
            "rules": [
                "hear-declarations",
                "hear-world",
                "ask-world",
                "watch-world",
                "mediator-watch",
                "mediator-own",
            ],
            "subjects": ["mediator"],
        },
    ]
    if not per_host:
        # negotiation (--negotiate): every agent publishes its intent on its cell's key and listens to
        # the cells around it; the intent's id is the agent's word (docs/protocol.md, "Negotiation")
        rules.append(_rule("negotiate", ALL_MESSAGES, ["ingress", "egress"], [f"{p}/cell/**"]))
    if per_host:
        # a host may be asked for any agent's table (it subscribes to agent/*/qtable/req)
        rules.extend(_hear("hear-qtable-requests", [f"{p}/agent/*/qtable/req"]))
    for first, ids in carriers(n_agents, per_host):
        if not per_host:
            name, keys = f"agent-{first}", [f"{p}/agent/{first}/**", f"{p}/alive/agent/{first}"]
        else:
            hid = f"h{first}"
            name = f"host-{hid}"
            keys = [f"{p}/host/{hid}/**"]
            for i in ids:
                keys += [
                    f"{p}/agent/{i}/qtable",
                    f"{p}/agent/{i}/checkpoint",
                    f"{p}/alive/agent/{i}/host/{hid}",
                ]
        rules.append(_rule(f"{name}-own", ALL_MESSAGES, ["ingress", "egress"], keys))
        subjects.append({"id": name, "usernames": [name]})
        extra = ["hear-qtable-requests", "hear-stations"] if per_host else ["negotiate", "hear-stations"]
        policies.append(
            {
                "rules": [
                    "hear-declarations",
                    "hear-world",
                    "ask-world",
                    "watch-world",
                    f"{name}-own",
                    "hear-advice",
                    *extra,
                ],
                "subjects": [name],
            }
        )
    for pol in policies:
        pol["rules"] = _with_receive(pol["rules"], rules)
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def carriers(n_agents: int, per_host: int) -> list[tuple[int, range]]:
    """(first id, ids) of each agent process (per_host 0) or learner host of per_host agents."""
    k = per_host or 1
    return [(first, range(first, min(n_agents, first + k))) for first in range(0, n_agents, k)]


def _write(path: Path, text: str, secret: bool) -> None:
    """Write ``text``; a file with a secret is created with mode 0600 from its first byte (no
    moment when another user could open it), replacing any file of that name."""
    if path.exists() or path.is_symlink():
        path.unlink()
    fd = os.open(
        path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600 if secret else 0o644
    )
    with os.fdopen(fd, "w") as f:
        f.write(text)


def _tls(out: Path) -> dict:
    """A private CA and a server certificate for the world (CA:FALSE), with openssl."""
    if shutil.which("openssl") is None:
        raise ConfigError("--tls needs openssl on the PATH")
    ca_key, ca, key, csr, cert = (
        out / n for n in ("ca.key", "ca.pem", "world.key", "world.csr", "world.pem")
    )
    ext = out / "world.ext"
    _write(
        ext,
        "basicConstraints=critical,CA:FALSE\nkeyUsage=digitalSignature,keyEncipherment\n"
        "extendedKeyUsage=serverAuth\nsubjectAltName=DNS:localhost,IP:127.0.0.1\n",
        secret=False,
    )

    def ossl(*args: str) -> None:
        old = os.umask(0o077)  # the keys openssl writes are 0600 as they are created
        try:
            r = subprocess.run(["openssl", *args], capture_output=True, text=True, timeout=60)
        finally:
            os.umask(old)
        if r.returncode != 0:
            raise ConfigError(f"openssl {args[0]} failed: {r.stderr.strip().splitlines()[-1:]}")

    ossl(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        str(ca_key),
        "-out",
        str(ca),
        "-days",
        "825",
        "-subj",
        "/CN=fleet private CA",
    )
    ossl(
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        str(key),
        "-out",
        str(csr),
        "-subj",
        "/CN=localhost",
    )
    ossl(
        "x509",
        "-req",
        "-in",
        str(csr),
        "-CA",
        str(ca),
        "-CAkey",
        str(ca_key),
        "-CAcreateserial",
        "-out",
        str(cert),
        "-days",
        "825",
        "-extfile",
        str(ext),
    )
    for f in (ca, cert):
        os.chmod(f, 0o644)  # certificates are public
    csr.unlink()
    ext.unlink()
    return {"ca": str(ca.resolve()), "key": str(key.resolve()), "cert": str(cert.resolve())}


def write_secure_config(
    out: Path, run: str, n_agents: int, tls: bool = False, per_host: int = 0
) -> list[Path]:
    """Write the world's, the monitor's, the operator's and each agent's (or, with
    ``per_host``, each learner host's) configuration."""
    check_run_id(run)
    if not 1 <= n_agents <= 100_000:
        raise ConfigError(f"--agents must be in 1-100000, got {n_agents}")
    if per_host < 0:
        raise ConfigError(f"--agents-per-host must be 0 (one user per agent) or more, got {per_host}")
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(out, 0o700)  # (an existing directory too: it holds the CA's key beside the credentials)
    users = {
        "world": secrets.token_urlsafe(18),
        "monitor": secrets.token_urlsafe(18),
        "operator": secrets.token_urlsafe(18),
        "mediator": secrets.token_urlsafe(18),
    }
    names = [f"host-h{first}" if per_host else f"agent-{first}" for first, _ in carriers(n_agents, per_host)]
    users.update({name: secrets.token_urlsafe(18) for name in names})
    dictionary = out / "credentials.txt"
    _write(dictionary, "".join(f"{u}:{pw}\n" for u, pw in users.items() if u != "world"), secret=True)
    certs = _tls(out) if tls else None
    written = [dictionary]

    def conf(user: str, router: bool) -> dict:
        usrpwd = {"user": user, "password": users[user]}
        if router:
            usrpwd["dictionary_file"] = str(dictionary.resolve())
        c: dict = {"transport": {"auth": {"usrpwd": usrpwd}}, "scouting": {"multicast": {"enabled": False}}}
        if certs is not None:
            tls_conf = (
                {"listen_private_key": certs["key"], "listen_certificate": certs["cert"]}
                if router
                else {"root_ca_certificate": certs["ca"]}
            )
            c["transport"]["link"] = {"tls": tls_conf}
        if router:
            c["access_control"] = acl(run, n_agents, per_host)
        return c

    for name, user, router in [
        ("world", "world", True),
        ("monitor", "monitor", False),
        ("operator", "operator", False),
        ("mediator", "mediator", False),
        *((n, n, False) for n in names),
    ]:
        path = out / f"{name}.json5"
        _write(path, json.dumps(conf(user, router), indent=2) + "\n", secret=True)
        written.append(path)
    return written
