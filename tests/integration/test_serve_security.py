"""Beyond loopback: the bound host decides whether reads need a token and whether TLS is due;
``auslun serve`` refuses a non-loopback host without TLS (exit 2, before binding), logs
``--insecure-http`` loudly, serves HTTPS and WSS with ``--tls-cert/--tls-key`` (``trustme``
certificates); ``auslun cert`` makes a pair a client can trust.

No test binds a non-loopback address: the refusal is checked with ``uvicorn.run`` replaced by
a stand-in that fails the test if it is reached, and the ``--insecure-http`` case with one that
only records its arguments.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import os
import ssl
import subprocess
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
import trustme
from cryptography import x509
from support_browser import auslun_command
from support_server import LiveServer, client_context, free_port
from websockets.sync.client import connect as ws_connect

from auslun_core.cli import main as cli_main
from gcs_server.settings import Settings, SettingsError, is_loopback_host
from gcs_server.tls import default_hosts, self_signed


@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.0.0.2", True), ("::1", True), ("[::1]", True), ("localhost", True),
    ("LocalHost", True), ("gcs.localhost", True),
    ("0.0.0.0", False), ("::", False), ("", False), ("192.168.1.20", False), ("10.0.0.5", False),
    ("2001:db8::1", False), ("no-such-host.invalid", False),
])
def test_is_loopback_host(host: str, loopback: bool) -> None:
    assert is_loopback_host(host) is loopback


def test_reads_need_a_token_exactly_off_loopback(tmp_path: Path) -> None:
    assert Settings(data_dir=tmp_path).reads_need_token is False
    assert Settings(data_dir=tmp_path, require_token=True).reads_need_token is True
    lan = Settings(data_dir=tmp_path, host="0.0.0.0", insecure_http=True)
    assert lan.reads_need_token is True and lan.loopback is False


def _pair(tmp_path: Path, *hosts: str) -> tuple[trustme.CA, Path, Path]:
    ca = trustme.CA()
    leaf = ca.issue_cert(*hosts)
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    leaf.private_key_pem.write_to_path(str(key))
    leaf.cert_chain_pems[0].write_to_path(str(cert))
    return ca, cert, key


def test_settings_validation_of_host_and_tls(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match=r"host: '0\.0\.0\.0' is not a loopback address.*--tls-cert.*"
                                            r"--insecure-http"):
        Settings(data_dir=tmp_path, host="0.0.0.0")
    with pytest.raises(SettingsError, match="host: '192.168.1.20'"):
        Settings.from_env({"AUSLUN_HOST": "192.168.1.20"})
    _, cert, key = _pair(tmp_path, "127.0.0.1")
    with pytest.raises(SettingsError, match=r"tls_key \(--tls-key\): needed with tls_cert"):
        Settings(data_dir=tmp_path, tls_cert=cert)
    with pytest.raises(SettingsError, match=r"tls_cert \(--tls-cert\): no file"):
        Settings(data_dir=tmp_path, tls_cert=tmp_path / "none.pem", tls_key=key)
    (tmp_path / "other").mkdir()
    _, other_cert, _ = _pair(tmp_path / "other", "127.0.0.1")
    with pytest.raises(SettingsError, match="are not a PEM certificate and its private key"):
        Settings(data_dir=tmp_path, tls_cert=other_cert, tls_key=key)
    ok = Settings(data_dir=tmp_path, host="0.0.0.0", tls_cert=cert, tls_key=key)
    assert ok.tls and ok.insecure_warning() is None and ok.reads_need_token
    # the environment and the command line meet before the check
    merged = Settings.from_env({"AUSLUN_HOST": "0.0.0.0"}, tls_cert=cert, tls_key=key)
    assert merged.tls and merged.host == "0.0.0.0"
    assert Settings.from_env({"AUSLUN_HOST": "0.0.0.0", "AUSLUN_INSECURE_HTTP": "1"}).insecure_http is True
    with pytest.raises(SettingsError, match="AUSLUN_REQUIRE_TOKEN: cannot read 'maybe' as 0 or 1"):
        Settings.from_env({"AUSLUN_REQUIRE_TOKEN": "maybe"})


def test_insecure_http_is_accepted_with_its_warning(tmp_path: Path) -> None:
    lan = Settings(data_dir=tmp_path, host="0.0.0.0", insecure_http=True)
    warning = lan.insecure_warning()
    assert warning is not None and warning.startswith("INSECURE") and "0.0.0.0" in warning
    assert Settings(data_dir=tmp_path, insecure_http=True).insecure_warning() is None  # loopback: nothing to say


def _no_bind(*args: Any, **kwargs: Any) -> None:
    raise AssertionError(f"uvicorn.run reached: {args} {kwargs}")


def test_serve_off_loopback_without_tls_exits_2_before_binding(tmp_path: Path, monkeypatch: Any,
                                                                capsys: Any) -> None:
    import uvicorn

    monkeypatch.setattr(uvicorn, "run", _no_bind)
    data = tmp_path / "var"
    for argv, env in ((["--host", "0.0.0.0"], {}), (["--host", "192.168.1.20"], {}),
                      ([], {"AUSLUN_HOST": "0.0.0.0"})):
        for k, v in env.items():
            monkeypatch.setenv(k, v)
        assert cli_main(["serve", "--data-dir", str(data), *argv]) == 2, argv
        err = capsys.readouterr().err
        assert "error: host:" in err and "not a loopback address" in err and "--tls-cert" in err, err
        assert "--insecure-http" in err
        for k in env:
            monkeypatch.delenv(k)
    assert not data.exists()  # nothing made: not even the token files


def test_serve_insecure_http_logs_loudly(tmp_path: Path, monkeypatch: Any, caplog: Any, capsys: Any) -> None:
    import uvicorn

    calls: list[dict[str, Any]] = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: calls.append({"app": app, **kw}))
    with caplog.at_level(logging.WARNING):
        assert cli_main(["serve", "--host", "0.0.0.0", "--insecure-http", "--data-dir", str(tmp_path / "var"),
                         "--viser-port", "0"]) == 0
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING and "INSECURE" in r.getMessage()]
    assert len(warnings) == 1 and "--insecure-http" in warnings[0].getMessage()
    assert "!!!!!!!!!!" in capsys.readouterr().err
    assert len(calls) == 1 and calls[0]["host"] == "0.0.0.0" and "ssl_certfile" not in calls[0]
    assert calls[0]["app"].state.settings.reads_need_token is True


def _wait_https(url: str, ctx: ssl.SSLContext, proc: subprocess.Popen[bytes], log: Path) -> httpx.Response:
    deadline = time.monotonic() + 30
    while True:
        assert proc.poll() is None, f"`auslun serve` exited with {proc.returncode}:\n{log.read_text()}"
        try:
            return httpx.get(url, verify=ctx, timeout=2)
        except httpx.HTTPError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_serve_https_and_wss_with_trustme_certificates(tmp_path: Path) -> None:
    ca, cert, key = _pair(tmp_path, "127.0.0.1", "localhost")
    ca_pem = tmp_path / "ca.pem"
    ca.cert_pem.write_to_path(str(ca_pem))
    port = free_port()
    log = tmp_path / "serve.log"
    env = dict(os.environ, AUSLUN_VISER_PORT=str(free_port()))
    with open(log, "w") as fh:
        proc = subprocess.Popen([*auslun_command(), "serve", "--host", "127.0.0.1", "--port", str(port),
                                 "--data-dir", str(tmp_path / "var"), "--tls-cert", str(cert), "--tls-key", str(key)],
                                stdout=fh, stderr=subprocess.STDOUT, env=env)
    try:
        ctx = client_context(ca_pem)
        r = _wait_https(f"https://127.0.0.1:{port}/api/health", ctx, proc, log)
        assert r.status_code == 200 and r.json()["status"] == "ok"
        assert f"https://127.0.0.1:{port}/" in log.read_text()
        with ws_connect(f"wss://127.0.0.1:{port}/ws/state", ssl=ctx, open_timeout=5) as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "state"
        token = (tmp_path / "var" / "token").read_text().strip()
        session = httpx.post(f"https://127.0.0.1:{port}/api/session", headers={"Authorization": f"Bearer {token}"},
                             verify=ctx, timeout=5)
        assert session.status_code == 200 and "Secure" in session.headers["set-cookie"]
        with pytest.raises(httpx.ConnectError):  # a client that does not trust the CA
            httpx.get(f"https://127.0.0.1:{port}/api/health", timeout=5)
        with pytest.raises(httpx.HTTPError):  # plain HTTP on the TLS port
            httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=5)
    finally:
        proc.terminate()
        proc.wait(timeout=15)


def test_auslun_cert_makes_a_pair_a_client_can_trust(tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "tls"
    assert cli_main(["cert", "--out", str(out), "--host", "127.0.0.1", "--host", "gcs-laptop", "--days", "30"]) == 0
    cert_path, key_path = out / "cert.pem", out / "key.pem"
    assert str(cert_path) in capsys.readouterr().out
    assert oct(key_path.stat().st_mode & 0o777) == "0o600"
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(a) for a in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    assert san.get_values_for_type(x509.DNSName) == ["gcs-laptop"]
    days = (cert.not_valid_after_utc - cert.not_valid_before_utc) / dt.timedelta(days=1)
    assert 30 <= days < 30.1
    # no overwrite without --force; bad input names the flag
    assert cli_main(["cert", "--out", str(out), "--host", "127.0.0.1"]) == 2
    assert "--force" in capsys.readouterr().err
    assert cli_main(["cert", "--out", str(tmp_path / "x"), "--host", "a b"]) == 2
    assert "--host" in capsys.readouterr().err
    assert cli_main(["cert", "--out", str(tmp_path / "y"), "--days", "0"]) == 2
    assert "--days" in capsys.readouterr().err
    # a real server with it, and a client that trusts exactly cert.pem (Python's default checks)
    settings = Settings(data_dir=tmp_path / "var", port=free_port(), scene=False, tls_cert=cert_path,
                        tls_key=key_path)
    with LiveServer(settings, ssl_files=(cert_path, key_path)) as srv:
        r = httpx.get(srv.url + "/api/health", verify=client_context(cert_path), timeout=5)
        assert r.status_code == 200


def test_default_cert_hosts() -> None:
    import socket

    hosts = default_hosts()
    assert hosts[0] == socket.gethostname() and "localhost" in hosts and "127.0.0.1" in hosts
    cert_pem, key_pem = self_signed(hosts, 1)
    san = x509.load_pem_x509_certificate(cert_pem).extensions.get_extension_for_class(x509.SubjectAlternativeName)
    assert [str(a) for a in san.value.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    assert "localhost" in san.value.get_values_for_type(x509.DNSName) and b"PRIVATE KEY" in key_pem
