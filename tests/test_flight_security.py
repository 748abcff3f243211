"""DDS Security (comshift.flight.security): the documents comshift writes, Cyclone enforcing them.

The first tests need only openssl. The others run comshift processes on the loopback interface
with Cyclone DDS 11.0.1 built with security (``interop/security/build_plugins.sh``; the PyPI
wheel has none) and skip, saying so, where that build is absent: one secured pair crosses; a
participant without security, one with another CA's identity, one with forged permissions, and
one whose permissions do not allow the topic, get nothing across; and the secured sample is not
in the clear on the wire (raw capture on ``lo``, skipped without CAP_NET_RAW); ``comshift sitl``
and ``comshift fly --arm`` fly secured while an unsecured ``fly`` finds no vehicle. The documents
are validated against OMG's schemas where ``interop/security/get_schemas.sh`` has fetched them
(and ``xmlschema`` is installed).
"""

from __future__ import annotations

import datetime as dt
import fnmatch
import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from comshift.cli import main
from comshift.errors import ComshiftInputError
from comshift.flight import px4_msgs, security

ROOT = Path(__file__).parents[1]
SRC = ROOT / "src"
CACHE_PYTHON = ROOT / "interop" / ".cache" / "dds-security" / "python"

needs_openssl = pytest.mark.skipif(shutil.which("openssl") is None, reason="no openssl command")


def _openssl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["openssl", *args], capture_output=True, text=True, check=False)


# --------------------------------------------------------------------------------------------
# The documents (openssl only)
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sec_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("openssl") is None:
        pytest.skip("no openssl command")
    d = tmp_path_factory.mktemp("sec") / "dds"
    security.init_security(d, ["node", "vehicle", "gcs:observer"], _DOMAIN)
    return d


_DOMAIN = 100 + os.getpid() % 100  # away from test_flight_node's 40..89


@needs_openssl
def test_init_writes_a_signed_folder_with_private_keys_private(sec_dir: Path) -> None:
    names = {p.relative_to(sec_dir).as_posix() for p in sec_dir.rglob("*") if p.is_file()}
    expect = {"ca.pem", "ca.key.pem", "governance.xml", "governance.p7s"}
    for n in ("node", "vehicle", "gcs"):
        expect |= {f"{n}/{f}" for f in ("cert.pem", "key.pem", "permissions.xml",
                                        "permissions.p7s")}
    assert names == expect
    assert sec_dir.stat().st_mode & 0o777 == 0o700
    for key in sec_dir.rglob("*key.pem"):
        assert key.stat().st_mode & 0o777 == 0o600, key
    assert not list(sec_dir.parent.glob(".dds.*")), "temporary folder left behind"
    ca = str(sec_dir / "ca.pem")
    for doc in ["governance", "node/permissions", "vehicle/permissions", "gcs/permissions"]:
        out = sec_dir / f"{doc}.verified"
        r = _openssl("smime", "-verify", "-text", "-in", str(sec_dir / f"{doc}.p7s"),
                     "-CAfile", ca, "-out", str(out))
        assert r.returncode == 0, r.stderr
        assert out.read_text() == (sec_dir / f"{doc}.xml").read_text()
        out.unlink()
    for n in ("node", "vehicle", "gcs"):
        r = _openssl("verify", "-CAfile", ca, str(sec_dir / n / "cert.pem"))
        assert r.returncode == 0 and "OK" in r.stdout, r.stderr


@needs_openssl
def test_governance_encrypts_everything_and_controls_access(sec_dir: Path) -> None:
    g = (sec_dir / "governance.xml").read_text()
    assert f"<domains><id>{_DOMAIN}</id></domains>" in g
    for rule in ("<enable_join_access_control>true<", "<allow_unauthenticated_participants>false<",
                 "<discovery_protection_kind>ENCRYPT<", "<liveliness_protection_kind>ENCRYPT<",
                 "<rtps_protection_kind>ENCRYPT<", "<topic_expression>*<",
                 "<enable_read_access_control>true<", "<enable_write_access_control>true<",
                 "<data_protection_kind>ENCRYPT<"):
        assert rule in g, rule


def _grants(xml: str) -> tuple[list[str], list[str]]:
    def topics(kind: str) -> list[str]:
        if f"<{kind}>" not in xml:
            return []
        part = xml.split(f"<{kind}>")[1].split(f"</{kind}>")[0]
        return [t.split("</topic>")[0] for t in part.split("<topic>")[1:]]

    return topics("publish"), topics("subscribe")


@needs_openssl
@pytest.mark.parametrize("ns", [None, "uav1", "fleet/uav2"])
def test_permissions_follow_the_roles_with_and_without_a_namespace(sec_dir: Path, ns) -> None:
    grants = {n: _grants((sec_dir / n / "permissions.xml").read_text())
              for n in ("node", "vehicle", "gcs")}

    def allowed(patterns: list[str], topic: str) -> bool:
        return any(fnmatch.fnmatchcase(topic, p) for p in patterns)

    for name, tp in px4_msgs.TOPICS.items():
        topic = px4_msgs.topic_name(name, ns)
        node_pub = tp.direction == "out"  # comshift publishes, PX4 reads fmu/in
        assert allowed(grants["node"][0], topic) is node_pub, topic
        assert allowed(grants["node"][1], topic) is not node_pub, topic
        assert allowed(grants["vehicle"][0], topic) is not node_pub, topic
        assert allowed(grants["vehicle"][1], topic) is node_pub, topic
        assert not allowed(grants["gcs"][0], topic) and allowed(grants["gcs"][1], topic)
    subject = _openssl("x509", "-in", str(sec_dir / "node" / "cert.pem"), "-noout", "-subject",
                       "-nameopt", "RFC2253").stdout.strip().removeprefix("subject=")
    perm = (sec_dir / "node" / "permissions.xml").read_text()
    assert f"<subject_name>{subject}</subject_name>" in perm
    assert "<default>DENY</default>" in perm


@needs_openssl
def test_init_refuses_an_existing_folder_unless_forced(tmp_path: Path) -> None:
    d = tmp_path / "dds"
    security.init_security(d, ["node"], 3)
    ca = (d / "ca.pem").read_bytes()
    with pytest.raises(ComshiftInputError, match="exists; pass --force"):
        security.init_security(d, ["node"], 3)
    assert (d / "ca.pem").read_bytes() == ca
    security.init_security(d, ["vehicle"], 4, force=True)
    assert (d / "ca.pem").read_bytes() != ca and not (d / "node").exists()
    assert "<id>4</id>" in (d / "governance.xml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dds"]


@pytest.mark.parametrize("names, match", [
    (["node", "node"], "given twice"), (["x"], "has no role"), (["a:pilot"], "has no role"),
    (["1node"], "is not a letter"), (["../x:node"], "is not a letter"), ([], "no participant"),
])
def test_bad_names_are_one_line_errors(tmp_path: Path, names, match) -> None:
    with pytest.raises(ComshiftInputError, match=match):
        security.init_security(tmp_path / "d", names, 0)
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("domain", [-1, 233, True])
def test_bad_domain_is_refused(tmp_path: Path, domain) -> None:
    with pytest.raises(ComshiftInputError, match="domain id"):
        security.init_security(tmp_path / "d", ["node"], domain)


@needs_openssl
def test_cli_init_and_xml(tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch) -> None:
    d = tmp_path / "dds"
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    for lib, _, _ in security.PLUGINS.values():
        (plugins / f"lib{lib}.so").write_bytes(b"")
    monkeypatch.setenv("ROS_DOMAIN_ID", "12")
    assert main(["dds-security", "init", str(d), "--names", "node,gcs:observer"]) == 0
    assert "domain 12" in capsys.readouterr().out
    assert main(["dds-security", "init", str(d)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main(["dds-security", "xml", str(d), "gcs", "--plugins", str(plugins)]) == 0
    xml = capsys.readouterr().out.strip()
    assert xml == security.security_xml(d, "gcs", plugins)
    assert xml.startswith("<Security><Authentication><Library path=")
    assert f"<Permissions>file:{d.resolve()}/gcs/permissions.p7s</Permissions>" in xml
    assert f'path="{plugins.resolve()}/libdds_security_crypto.so"' in xml
    assert main(["dds-security", "xml", str(d), "vehicle", "--plugins", str(plugins)]) == 2
    assert "no participant 'vehicle'" in capsys.readouterr().err


def test_missing_plugins_name_the_build(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(security.PLUGINS_ENV, str(tmp_path))
    with pytest.raises(ComshiftInputError) as err:
        security.find_plugins()
    msg = str(err.value)
    assert "libdds_security_auth.so" in msg and "interop/security/build_plugins.sh" in msg
    assert "\n" not in msg


def test_with_security_puts_the_element_in_the_domain(monkeypatch) -> None:
    from comshift.flight import dds

    base = dds.loopback_config()
    out = security.with_security(base, "<Security><X/></Security>")
    assert out == base.replace("</Domain>", "<Security><X/></Security></Domain>")
    monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
    alone = security.with_security(None, "<Security/>")
    assert alone == ('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any">'
                     "<Security/></Domain></CycloneDDS>")
    monkeypatch.setenv("CYCLONEDDS_URI", "file:///etc/cdds.xml")
    assert security.with_security(None, "<Security/>") == f"file:///etc/cdds.xml,{alone}"
    with pytest.raises(ComshiftInputError, match="no single </Domain>"):
        security.with_security("<CycloneDDS/>", "<Security/>")
    with pytest.raises(ComshiftInputError, match="has a <Security> element already"):
        security.with_security(out, "<Security/>")


@needs_openssl
def test_secure_config_refuses_a_binding_without_security(sec_dir: Path, tmp_path: Path) -> None:
    """The PyPI wheel (this process's binding, normally): one line naming the build."""
    if security.cyclone_has_security():
        pytest.skip("this process's cyclonedds has DDS Security")
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    for lib, _, _ in security.PLUGINS.values():
        (plugins / f"lib{lib}.so").write_bytes(b"")
    with pytest.raises(ComshiftInputError) as err:
        security.secure_config(sec_dir, "node", None, plugins)
    msg = str(err.value)
    assert "built without DDS Security" in msg and "build_plugins.sh" in msg and "\n" not in msg


# --------------------------------------------------------------------------------------------
# The documents against OMG's schemas (interop/security/get_schemas.sh; skipped without them)
# --------------------------------------------------------------------------------------------

SCHEMAS = ROOT / "interop" / ".cache" / "dds-security" / "xsd"


@pytest.fixture(scope="module")
def omg_schemas() -> dict:
    """OMG DDS Security 1.1's governance and permissions schemas, loaded (else skip)."""
    xmlschema = pytest.importorskip("xmlschema", reason="xmlschema not installed (pip install "
                                    "comshift[test])")
    where = Path(os.environ.get("COMSHIFT_DDS_SECURITY_XSD") or SCHEMAS)
    files = {doc: where / f"{doc}.xsd" for doc in ("governance", "permissions")}
    if not all(f.is_file() for f in files.values()):
        pytest.skip(f"OMG DDS Security schemas not in {where}: get them with "
                    "interop/security/get_schemas.sh")
    return {doc: xmlschema.XMLSchema(str(f)) for doc, f in files.items()}


@needs_openssl
def test_documents_are_valid_against_the_omg_schemas(sec_dir: Path, omg_schemas: dict) -> None:
    omg_schemas["governance"].validate(str(sec_dir / "governance.xml"))
    for n in ("node", "vehicle", "gcs"):
        omg_schemas["permissions"].validate(str(sec_dir / n / "permissions.xml"))


@needs_openssl
def test_the_schemas_do_reject_a_bad_document(sec_dir: Path, omg_schemas: dict) -> None:
    """The validation is not vacuous: a protection kind the schema lacks, a rule out of order."""
    g = (sec_dir / "governance.xml").read_text()
    assert not omg_schemas["governance"].is_valid(
        g.replace("<rtps_protection_kind>ENCRYPT<", "<rtps_protection_kind>SCRAMBLE<"))
    p = (sec_dir / "node" / "permissions.xml").read_text()
    default = "\n      <default>DENY</default>"
    moved = p.replace(default, "").replace("<validity>", default.strip() + "<validity>")
    assert moved != p and not omg_schemas["permissions"].is_valid(moved)
    assert omg_schemas["permissions"].is_valid(p)


# --------------------------------------------------------------------------------------------
# Cyclone DDS enforcing them, between processes (needs the security build)
# --------------------------------------------------------------------------------------------

CHILD = r'''
import json, sys, time
from dataclasses import dataclass
from pathlib import Path
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from comshift.flight import dds

@dataclass
class Note(IdlStruct, typename="comshift_test::Note"):
    text: str

mode, secure, domain, secs, text = sys.argv[1:6]
topics = sys.argv[6:]
cfg = dds.loopback_config()
if secure.startswith("participant="):  # DIR/NAME: as the flight link does it
    from comshift.flight import security
    sec_dir, _, name = secure.removeprefix("participant=").rpartition("/")
    cfg = security.secure_config(Path(sec_dir), name, cfg)
elif secure != "-":  # a file holding a <Security> element, made by the test
    from comshift.flight import security
    cfg = security.with_security(cfg, Path(secure).read_text())
dp = dds.participant(int(domain), cfg)
end = time.monotonic() + float(secs)
if mode == "write":
    try:
        w = DataWriter(dp, Topic(dp, topics[0], Note), qos=dds.writer_qos())
    except Exception as exc:  # noqa: BLE001
        print(json.dumps({"refused": str(exc)}), flush=True)
        sys.exit(0)
    n = 0
    while time.monotonic() < end:
        w.write(Note(text))
        n += 1
        time.sleep(0.05)
    print(json.dumps({"wrote": n}), flush=True)
else:
    rs = {t: DataReader(dp, Topic(dp, t, Note), qos=dds.reader_qos(depth=16)) for t in topics}
    got = dict.fromkeys(topics, 0)
    while time.monotonic() < end:
        for t, r in rs.items():
            got[t] += sum(1 for s in r.take(N=16) if getattr(s, "text", "").startswith(text))
        time.sleep(0.05)
    print(json.dumps({"got": got}), flush=True)
'''


def _env(pythonpath: list[Path | str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("CYCLONEDDS_URI",)}
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in pythonpath)
    return env


@pytest.fixture(scope="module")
def secure_env() -> dict[str, str]:
    """The environment of a process whose cyclonedds has DDS Security (else skip, saying why)."""
    given = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = _env([SRC, *given, *([CACHE_PYTHON] if CACHE_PYTHON.is_dir() else [])])
    probe = subprocess.run(
        [sys.executable, "-c", "from comshift.flight import security as s; "
         "s.find_plugins(); s.check_cyclone_security()"],
        env=env, capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        why = (probe.stderr.strip().splitlines() or ["?"])[-1]
        pytest.skip(f"Cyclone DDS with security not available: {why.split(': ', 1)[-1]}")
    return env


class _Capture:
    """Every packet on ``lo`` (AF_PACKET), searched for markers; needs CAP_NET_RAW."""

    def __init__(self, markers: list[bytes]) -> None:
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0003))
        self.sock.bind(("lo", 0))
        self.sock.settimeout(0.2)
        self.markers = markers
        self.seen = dict.fromkeys(markers, 0)
        self.rtps = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                pkt = self.sock.recv(65536)
            except TimeoutError:
                continue
            self.rtps += b"RTPS" in pkt
            for m in self.markers:
                self.seen[m] += m in pkt

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


def _start(env: dict[str, str], script: Path, *args: object) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(script), *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _result(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.strip().splitlines()[-1])


def _fragment(tmp: Path, name: str, xml: str) -> Path:
    path = tmp / f"{name}.xml"
    path.write_text(xml)
    return path


def test_cyclone_enforces_authentication_access_control_and_encryption(
        sec_dir: Path, secure_env: dict[str, str], tmp_path: Path) -> None:
    """All at once on one domain, one topic per case, in one 8-second window:

    vehicle_command      secured node -> secured vehicle: crosses; a plain reader gets nothing
    trajectory_setpoint  plain writer -> secured vehicle: nothing (plain reader: crosses)
    actuator_motors      node identity of another CA -> secured vehicle: nothing
    actuator_servos      valid observer identity with forged (other CA) permissions: nothing
    offboard_control_mode  observer (may not publish): its writer is refused
    """
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    plain_env = _env([SRC])
    rogue = tmp_path / "rogue"
    security.init_security(rogue, ["node", "gcs:node"], _DOMAIN)
    frag = {"gcs": _fragment(tmp_path, "gcs", security.security_xml(sec_dir, "gcs"))}
    frag["other_ca"] = _fragment(tmp_path, "other_ca", security.security_xml(rogue, "node"))
    # The real CA's gcs identity (an observer), with permissions to publish like the node that
    # the rogue CA signed for its subject: the vehicle checks them against the real CA.
    forged = security.security_xml(rogue, "gcs")
    for tag, f in (("IdentityCA", "ca.pem"), ("IdentityCertificate", "gcs/cert.pem"),
                   ("PrivateKey", "gcs/key.pem")):
        forged = forged.replace(f"<{tag}>file:{rogue.resolve()}/{f}",
                                f"<{tag}>file:{sec_dir.resolve()}/{f}")
    assert forged.count(str(sec_dir.resolve())) == 3
    frag["forged"] = _fragment(tmp_path, "forged", forged)

    t = {n: px4_msgs.topic_name(n) for n in ("vehicle_command", "trajectory_setpoint",
                                             "actuator_motors", "actuator_servos",
                                             "offboard_control_mode")}
    secret = f"COMSHIFT-SECRET-{secrets.token_hex(8)}"
    plain = f"COMSHIFT-PLAIN-{secrets.token_hex(8)}"
    try:
        cap = _Capture([secret.encode(), plain.encode()])
    except PermissionError:
        cap = None
    window = 8.0
    try:
        readers = {
            "vehicle": _start(secure_env, script, "read", f"participant={sec_dir}/vehicle",
                              _DOMAIN, window,
                              "COMSHIFT-", *t.values()),
            "plain": _start(plain_env, script, "read", "-", _DOMAIN, window, "COMSHIFT-",
                            t["vehicle_command"], t["trajectory_setpoint"]),
        }
        writers = {
            "node": _start(secure_env, script, "write", f"participant={sec_dir}/node", _DOMAIN,
                           window, secret, t["vehicle_command"]),
            "plain": _start(plain_env, script, "write", "-", _DOMAIN, window, plain,
                            t["trajectory_setpoint"]),
            "other_ca": _start(secure_env, script, "write", frag["other_ca"], _DOMAIN, window,
                               "COMSHIFT-OTHER-CA", t["actuator_motors"]),
            "forged": _start(secure_env, script, "write", frag["forged"], _DOMAIN, window,
                             "COMSHIFT-FORGED", t["actuator_servos"]),
            "observer": _start(secure_env, script, "write", frag["gcs"], _DOMAIN, window,
                               "COMSHIFT-OBSERVER", t["offboard_control_mode"]),
        }
        wrote = {n: _result(p) for n, p in writers.items()}
        got = {n: _result(p)["got"] for n, p in readers.items()}
    finally:
        if cap is not None:
            cap.stop()

    seen = None if cap is None else {"rtps_packets": cap.rtps,
                                     **{m.decode()[:15]: k for m, k in cap.seen.items()}}
    print("dds-security:", json.dumps({"wrote": wrote, "got": got, "captured": seen}))
    for n in ("node", "plain", "other_ca", "forged"):
        assert wrote[n].get("wrote", 0) > 50, (n, wrote[n])
    assert "NOT_ALLOWED_BY_SECURITY" in wrote["observer"].get("refused", ""), wrote["observer"]
    # (a) the secured pair crosses; the plain pair too (so the window was long enough)
    assert got["vehicle"][t["vehicle_command"]] > 0, got
    assert got["plain"][t["trajectory_setpoint"]] > 0, got
    # (b) no security, or another CA: nothing either way
    assert got["plain"][t["vehicle_command"]] == 0, got
    assert got["vehicle"][t["trajectory_setpoint"]] == 0, got
    assert got["vehicle"][t["actuator_motors"]] == 0, got
    # (c) permissions: forged ones are not accepted; a topic not granted cannot be written
    assert got["vehicle"][t["actuator_servos"]] == 0, got
    assert got["vehicle"][t["offboard_control_mode"]] == 0, got
    # (d) on the wire: the plain sample in the clear, the secured one never
    if cap is None:
        pytest.skip("no raw capture on lo (needs CAP_NET_RAW): encryption not checked")
    assert cap.rtps > 0 and cap.seen[plain.encode()] > 0, (cap.rtps, cap.seen)
    assert cap.seen[secret.encode()] == 0, cap.seen


def test_a_secured_participant_fails_cleanly_on_a_bad_permissions_file(
        sec_dir: Path, secure_env: dict[str, str], tmp_path: Path) -> None:
    """Permissions whose signature does not verify: the participant is not created at all."""
    d = tmp_path / "dds"
    shutil.copytree(sec_dir, d)
    p7s = d / "node" / "permissions.p7s"
    p7s.write_text(p7s.read_text().replace("<default>DENY</default>", "<default>ALLOW</default>"))
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    frag = _fragment(tmp_path, "node", security.security_xml(d, "node"))
    proc = _start(secure_env, script, "write", frag, _DOMAIN, 0.1, "x",
                  px4_msgs.topic_name("vehicle_command"))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "DDSException" in err, (out, err[-2000:])


def test_documents_are_dated_now(sec_dir: Path) -> None:
    perm = (sec_dir / "node" / "permissions.xml").read_text()
    start = perm.split("<not_before>")[1].split("<")[0]
    t0 = dt.datetime.fromisoformat(start).replace(tzinfo=dt.UTC)
    assert dt.timedelta(hours=23) < dt.datetime.now(dt.UTC) - t0 < dt.timedelta(hours=25)


def test_sitl_and_fly_secured_over_dds(sec_dir: Path, secure_env: dict[str, str],
                                       tmp_path: Path) -> None:
    """``comshift sitl`` (vehicle) and ``comshift fly --arm`` (node), each secured through
    ``CYCLONEDDS_URI`` (``dds-security xml --config loopback``, ``interfaces: default``), fly the
    plan; ``fly`` without security on the same domain finds no vehicle."""
    import yaml

    from conftest import push_scenario

    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump(push_scenario(dp=0.6, hold=3.0).model_dump(mode="json")))
    cfg = tmp_path / "flight.yaml"
    cfg.write_text("wait_for_vehicle_s: 30.0\ninterfaces: default\n")
    # the node through its flight configuration's security section (comshift's loopback
    # configuration plus the <Security> element), the vehicle through CYCLONEDDS_URI
    node_cfg = tmp_path / "node.yaml"
    node_cfg.write_text(f"wait_for_vehicle_s: 30.0\nsecurity: {{dir: {sec_dir}, name: node}}\n")
    env = {}
    for name in ("vehicle", "node"):
        xml = tmp_path / f"{name}.xml"
        out = subprocess.run([sys.executable, "-m", "comshift", "dds-security", "xml",
                              str(sec_dir), name, "--config", "loopback"], env=secure_env,
                             capture_output=True, text=True, timeout=60, check=True).stdout
        xml.write_text(out)
        env[name] = {**secure_env, "ROS_DOMAIN_ID": str(_DOMAIN),
                     "CYCLONEDDS_URI": xml.as_uri()}
    sitl = subprocess.Popen([sys.executable, "-m", "comshift", "sitl", str(plan), "--config",
                             str(cfg), "--duration", "90", "--out", str(tmp_path / "sitl")],
                            env=env["vehicle"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        plain_cfg = tmp_path / "plain.yaml"
        plain_cfg.write_text("wait_for_vehicle_s: 4.0\n")
        stray = subprocess.run([sys.executable, "-m", "comshift", "fly", str(plan), "--dry-run",
                                "--config", str(plain_cfg), "--quiet", "--out",
                                str(tmp_path / "stray")], capture_output=True, text=True,
                               timeout=120, env={**_env([SRC]), "ROS_DOMAIN_ID": str(_DOMAIN)})
        proc = subprocess.run([sys.executable, "-m", "comshift", "fly", str(plan), "--arm",
                               "--config", str(node_cfg), "--quiet", "--out",
                               str(tmp_path / "fly")], capture_output=True, text=True,
                              timeout=180, env={**secure_env, "ROS_DOMAIN_ID": str(_DOMAIN)})
    finally:
        sitl.terminate()
        sitl.wait(timeout=30)
    assert stray.returncode == 1 and "no vehicle" in stray.stderr, stray.stderr
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "fly" / "summary.json").read_text())
    assert s["outcome"] == "complete", s
