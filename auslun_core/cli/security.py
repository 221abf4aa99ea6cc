"""``auslun token rotate`` (a new operator or viewer token) and ``auslun cert`` (a self-signed TLS
certificate for ``auslun serve --tls-cert --tls-key``).  Part of the command-line edge: prints,
exit code 2 with a message naming the flag."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from auslun_core.cli.common import CliError, emit

DEFAULT_DATA_DIR = "./var"


def _data_dir(arg: str | None) -> Path:
    return Path(arg or os.environ.get("AUSLUN_DATA_DIR") or DEFAULT_DATA_DIR)


def cmd_token_rotate(args: argparse.Namespace) -> int:
    from gcs_server.tokens import Role, rotate_token, token_path

    data_dir = _data_dir(args.data_dir)
    # decision: the data directory must exist: a mistyped one would otherwise get a token of its
    # own while the server's stayed as it was
    if not data_dir.is_dir():
        raise CliError(f"--data-dir: {data_dir} is not a directory (the server's data directory, default ./var "
                       "or AUSLUN_DATA_DIR)")
    role: Role = "viewer" if args.viewer else "operator"
    token = rotate_token(data_dir, role)
    emit(f"new {role} token (in {token_path(data_dir, role)}, mode 0600): {token}")
    emit(f"the old {role} token and the console sessions made with it no longer work; a running server takes "
         "the new one at its next request", err=True)
    return 0


def cmd_cert(args: argparse.Namespace) -> int:
    from gcs_server.tls import default_hosts, self_signed, write_pair

    hosts = args.host or default_hosts()
    try:
        cert_pem, key_pem = self_signed(hosts, args.days)
    except ValueError as exc:
        raise CliError(f"--{exc}") from exc
    out = Path(args.out) if args.out else _data_dir(None)
    try:
        cert_path, key_path = write_pair(out, cert_pem, key_pem, overwrite=args.force)
    except FileExistsError as exc:
        raise CliError(f"--out: {exc}") from exc
    emit(f"self-signed certificate for {', '.join(hosts)}, valid {args.days} days: {cert_path} (key {key_path}, "
         "mode 0600)")
    emit(f"serve with: auslun serve --host HOST --tls-cert {cert_path} --tls-key {key_path}", err=True)
    return 0


def add_parsers(sub: Any) -> None:
    """Register ``auslun token`` and ``auslun cert``."""
    t = sub.add_parser("token", help="the server's access tokens",
                       description="The operator's token (DATA_DIR/token) commands; the viewer's "
                                   "(DATA_DIR/viewer-token) reads and watches only.")
    tsub = t.add_subparsers(dest="token_command", required=True, metavar="ACTION")
    r = tsub.add_parser("rotate", help="write a new token (the old one stops working at once)",
                        description="Write a new token atomically (mode 0600). A running server takes it at its "
                                    "next request, without a restart; the old token and the console sessions made "
                                    "with it stop working.")
    r.add_argument("--data-dir", help="the server's data directory (default ./var, AUSLUN_DATA_DIR)")
    r.add_argument("--viewer", action="store_true", help="rotate the viewer's token (default: the operator's)")
    r.set_defaults(func=cmd_token_rotate)
    c = sub.add_parser("cert", help="make a self-signed TLS certificate for `auslun serve --tls-cert --tls-key`",
                       description="Write cert.pem and key.pem (the key with mode 0600): a self-signed "
                                   "certificate (ECDSA P-256) whose subject alternative names are the given hosts "
                                   "and addresses.")
    c.add_argument("--out", metavar="DIR", help="where to write them (default: the data directory, ./var or "
                                                "AUSLUN_DATA_DIR)")
    c.add_argument("--host", action="append", metavar="NAME",
                   help="a host name or IP address the server is reached by (repeat for more; default: this "
                        "machine's host name, localhost and 127.0.0.1)")
    c.add_argument("--days", type=int, default=365, help="days of validity (default 365)")
    c.add_argument("--force", action="store_true", help="replace an existing cert.pem / key.pem")
    c.set_defaults(func=cmd_cert)
