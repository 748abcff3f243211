"""DDS Security for the flight link: certificates, governance and permissions, and Cyclone's XML.

OMG DDS Security through Cyclone DDS's built-in plugins (``dds_security_auth``,
``dds_security_ac``, ``dds_security_crypto``): every participant authenticates with a certificate
of one CA, may join the domain and use a topic only as its signed permissions allow, and all of
RTPS (discovery, liveliness, data) is encrypted (AES-GCM with keys exchanged after the handshake).

The PyPI wheel ``cyclonedds`` 11.0.1 is built without security (its libddsc rejects the
``<Security>`` element); ``interop/security/build_plugins.sh`` builds Cyclone DDS 11.0.1 with
security, its plugins and the Python binding against it (see ``docs/dds-security.md``).

:func:`init_security` writes a folder::

    DIR/ca.pem, ca.key.pem         the CA (identity CA and permissions CA in one); key 0600
    DIR/governance.xml, .p7s       the domain's rules, signed (S/MIME) by the CA
    DIR/<name>/cert.pem, key.pem   the participant's identity; key 0600
    DIR/<name>/permissions.xml, .p7s   what it may publish and subscribe, signed by the CA

and :func:`security_xml` the ``<Security>`` element of Cyclone's ``<Domain>`` for one participant;
:func:`secure_config` puts it into a Cyclone configuration (for ``Domain(id, config)``).
Roles: ``node`` publishes the ``fmu/in`` topics of :data:`comshift.flight.px4_msgs.TOPICS` and
subscribes to the ``fmu/out`` ones; ``vehicle`` (``comshift sitl``, a PX4 bridge) the reverse;
``observer`` (a logger, a ground station) subscribes to both and publishes nothing. Topic names
are allowed with no namespace and with any (``rt/*/fmu/...``).
"""

from __future__ import annotations

import ctypes
import datetime as _dt
import os
import re
import secrets
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from comshift.errors import ComshiftInputError
from comshift.flight import px4_msgs

#: The Cyclone DDS version the plugins must be built from (that of the cyclonedds wheel).
CYCLONEDDS_VERSION = "11.0.1"

#: Environment variable naming the folder of the security plugins (``libdds_security_*.so``).
PLUGINS_ENV = "COMSHIFT_DDS_SECURITY_PLUGINS"

#: The command that builds Cyclone DDS with security, its plugins and the Python binding.
BUILD_COMMAND = ("interop/security/build_plugins.sh "
                 "(then: source interop/.cache/dds-security/env.sh)")

#: Plugin library names (without ``lib`` and the suffix) and their init/finalize functions.
PLUGINS = {
    "Authentication": ("dds_security_auth", "init_authentication", "finalize_authentication"),
    "Cryptographic": ("dds_security_crypto", "init_crypto", "finalize_crypto"),
    "AccessControl": ("dds_security_ac", "init_access_control", "finalize_access_control"),
}

#: Participant roles and the topic directions they publish and subscribe (px4_msgs directions).
ROLES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "node": (("out",), ("in",)),
    "vehicle": (("in",), ("out",)),
    "observer": ((), ("in", "out")),
}

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,63}$")
_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
# Where build_plugins.sh puts the plugins in a source checkout (src/comshift/flight/ -> root).
_CHECKOUT_PLUGINS = (Path(__file__).resolve().parents[3] / "interop" / ".cache" / "dds-security"
                     / "cyclonedds" / "lib")

_OPENSSL_CNF = """\
[req]
distinguished_name = dn
prompt = no
[dn]
CN = unused
[v3_ca]
basicConstraints = critical, CA:TRUE
keyUsage = critical, keyCertSign, cRLSign, digitalSignature
subjectKeyIdentifier = hash
[v3_leaf]
basicConstraints = critical, CA:FALSE
keyUsage = critical, digitalSignature
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid
"""


# --------------------------------------------------------------------------------------------
# Names, roles and topics
# --------------------------------------------------------------------------------------------


def parse_names(names: Sequence[str]) -> dict[str, str]:
    """Participant name -> role from ``name`` or ``name:role`` items (``name`` alone: its role).

    Raises:
        ComshiftInputError: A bad or repeated name, or an unknown role.
    """
    out: dict[str, str] = {}
    for item in names:
        name, _, role = str(item).strip().partition(":")
        role = role or name
        if not _NAME.match(name):
            raise ComshiftInputError(f"DDS security: participant name {name!r} is not a letter "
                                     "followed by up to 63 letters, digits, '_' or '-'")
        if role not in ROLES:
            raise ComshiftInputError(f"DDS security: participant {name!r} has no role (want "
                                     f"NAME:ROLE with ROLE one of {', '.join(ROLES)})")
        if name in out:
            raise ComshiftInputError(f"DDS security: participant name {name!r} given twice")
        out[name] = role
    if not out:
        raise ComshiftInputError("DDS security: no participant names")
    return out


def role_topics(role: str, *, topics_prefix: str = "rt/") -> tuple[list[str], list[str]]:
    """(published, subscribed) topic names and patterns of ``role``.

    Each topic of :data:`comshift.flight.px4_msgs.TOPICS` comes twice: without a namespace
    (``rt/fmu/in/vehicle_command``) and with any (``rt/*/fmu/in/vehicle_command``).
    """
    pub_dirs, sub_dirs = ROLES[role]

    def names(directions: tuple[str, ...]) -> list[str]:
        out = []
        for tp in px4_msgs.TOPICS.values():
            if tp.direction in directions:
                path = tp.ros_name().lstrip("/")  # fmu/<in|out>/<name>[_v<n>]
                out += [f"{topics_prefix}{path}", f"{topics_prefix}*/{path}"]
        return out

    return names(pub_dirs), names(sub_dirs)


# --------------------------------------------------------------------------------------------
# Documents
# --------------------------------------------------------------------------------------------


def governance_xml(domain_id: int) -> str:
    """The governance document: authenticated participants only, everything encrypted.

    Join access control on; discovery, liveliness and RTPS messages encrypted; every topic
    (``*``) with read and write access control and its data and metadata encrypted.
    """
    d = int(domain_id)
    return f"""\
<?xml version="1.0" encoding="utf-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" \
xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id>{d}</id></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"""


def permissions_xml(name: str, subject: str, domain_id: int, publish: Sequence[str],
                    subscribe: Sequence[str], not_before: _dt.datetime,
                    not_after: _dt.datetime) -> str:
    """The permissions document of one participant (one grant, default DENY).

    Args:
        name: The grant's name (the participant's).
        subject: The identity certificate's subject, RFC 2253 (``CN=node,O=comshift``): Cyclone
            compares it with the certificate's as strings.
        domain_id: The one domain granted.
        publish: Topic names or fnmatch patterns it may publish.
        subscribe: Topic names or fnmatch patterns it may subscribe to.
        not_before: Start of the grant's validity.
        not_after: End of the grant's validity.
    """

    def rule(kind: str, topics: Sequence[str]) -> str:
        if not topics:
            return ""
        items = "".join(f"\n            <topic>{escape(t)}</topic>" for t in topics)
        return (f"\n        <{kind}>\n          <topics>{items}\n          </topics>"
                f"\n        </{kind}>")

    def stamp(t: _dt.datetime) -> str:
        return t.astimezone(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%S")

    rules = rule("publish", publish) + rule("subscribe", subscribe)
    return f"""\
<?xml version="1.0" encoding="utf-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" \
xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name={quoteattr(name)}>
      <subject_name>{escape(subject)}</subject_name>
      <validity>
        <not_before>{stamp(not_before)}</not_before>
        <not_after>{stamp(not_after)}</not_after>
      </validity>
      <allow_rule>
        <domains><id>{int(domain_id)}</id></domains>{rules}
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"""


# --------------------------------------------------------------------------------------------
# The folder
# --------------------------------------------------------------------------------------------


def _openssl(*args: str, cwd: Path) -> str:
    exe = shutil.which("openssl")
    if exe is None:
        raise ComshiftInputError("DDS security: the openssl command is not on PATH (Debian: "
                                 "apt-get install openssl)")
    proc = subprocess.run([exe, *args], cwd=cwd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
        raise ComshiftInputError(f"DDS security: openssl {args[0]} failed: {last}")
    return proc.stdout


def _new_key(path: Path, cwd: Path) -> None:
    _openssl("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256",
             "-out", path.name, cwd=cwd)
    (cwd / path.name).chmod(0o600)


def init_security(dir: Path, names: Sequence[str], domain_id: int, *, topics_prefix: str = "rt/",
                  force: bool = False, valid_days: int = 3650) -> dict[str, str]:
    """Write a CA, identities, governance and permissions for ``names`` on ``domain_id``.

    The folder is made beside ``dir`` with mode 0700 and renamed into place when complete
    (private keys 0600), so ``dir`` is either the old folder or the whole new one.

    Args:
        dir: The folder to create.
        names: Participant names, ``name`` (a role: node, vehicle, observer) or ``name:role``.
        domain_id: The DDS domain the documents grant (0..232).
        topics_prefix: Prefix of the DDS topic names (ROS 2's ``rt/``).
        force: Replace an existing ``dir``.
        valid_days: Validity of the certificates and permissions, from now.

    Returns:
        Participant name -> role.

    Raises:
        ComshiftInputError: A bad name, role, domain or folder, or openssl failed.
    """
    from comshift.flight.dds import MAX_DOMAIN_ID

    roles = parse_names(names)
    if isinstance(domain_id, bool) or not 0 <= int(domain_id) <= MAX_DOMAIN_ID:
        raise ComshiftInputError(f"DDS security: domain id {domain_id!r} is outside "
                                 f"[0, {MAX_DOMAIN_ID}]")
    if not 1 <= int(valid_days) <= 36500:
        raise ComshiftInputError(f"DDS security: valid_days {valid_days!r} is outside [1, 36500]")
    dest = Path(dir)
    if dest.exists() and not force:
        raise ComshiftInputError(f"{dest}: exists; pass --force (force=True) to replace it")
    if dest.exists() and not dest.is_dir():
        raise ComshiftInputError(f"{dest}: exists and is not a folder")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))  # mode 0700
    try:
        _write_folder(tmp, roles, int(domain_id), topics_prefix, int(valid_days))
        if dest.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.old.", dir=dest.parent))
            dest.rename(old / "d")
            tmp.rename(dest)
            shutil.rmtree(old)
        else:
            tmp.rename(dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return roles


def _write_folder(out: Path, roles: dict[str, str], domain_id: int, topics_prefix: str,
                  days: int) -> None:
    (out / "openssl.cnf").write_text(_OPENSSL_CNF)
    cnf = ("-config", "openssl.cnf")
    _new_key(out / "ca.key.pem", out)
    _openssl("req", *cnf, "-new", "-x509", "-sha256", "-key", "ca.key.pem", "-days", str(days),
             "-subj", "/O=comshift/CN=comshift DDS CA", "-extensions", "v3_ca", "-out", "ca.pem",
             cwd=out)
    (out / "governance.xml").write_text(governance_xml(domain_id))
    _openssl("smime", "-sign", "-text", "-signer", "ca.pem", "-inkey", "ca.key.pem",
             "-in", "governance.xml", "-out", "governance.p7s", cwd=out)
    now = _dt.datetime.now(_dt.UTC).replace(microsecond=0)
    not_before, not_after = now - _dt.timedelta(days=1), now + _dt.timedelta(days=days)
    for name, role in roles.items():
        (out / name).mkdir(mode=0o700)
        _new_key(out / name / "key.pem", out / name)
        _openssl("req", "-config", "../openssl.cnf", "-new", "-key", "key.pem",
                 "-subj", f"/O=comshift/CN={name}", "-out", "cert.csr", cwd=out / name)
        _openssl("x509", "-req", "-sha256", "-in", "cert.csr", "-CA", "../ca.pem",
                 "-CAkey", "../ca.key.pem", "-set_serial", str(secrets.randbits(63)),
                 "-days", str(days), "-extfile", "../openssl.cnf", "-extensions", "v3_leaf",
                 "-out", "cert.pem", cwd=out / name)
        (out / name / "cert.csr").unlink()
        subject = _openssl("x509", "-in", "cert.pem", "-noout", "-subject", "-nameopt", "RFC2253",
                           cwd=out / name).strip().removeprefix("subject=").strip()
        publish, subscribe = role_topics(role, topics_prefix=topics_prefix)
        (out / name / "permissions.xml").write_text(permissions_xml(
            name, subject, domain_id, publish, subscribe, not_before, not_after))
        _openssl("smime", "-sign", "-text", "-signer", "../ca.pem", "-inkey", "../ca.key.pem",
                 "-in", "permissions.xml", "-out", "permissions.p7s", cwd=out / name)
        (out / name).chmod(0o755)
    (out / "openssl.cnf").unlink()
    for path in out.rglob("*"):
        if path.is_file():
            path.chmod(0o600 if path.name.endswith("key.pem") else 0o644)


# --------------------------------------------------------------------------------------------
# Cyclone DDS: the plugins, the library, the XML
# --------------------------------------------------------------------------------------------


def find_plugins(plugin_dir: Path | str | None = None) -> Path:
    """The folder holding Cyclone's three security plugins.

    Looks in ``plugin_dir``, else ``$COMSHIFT_DDS_SECURITY_PLUGINS``, else where
    ``interop/security/build_plugins.sh`` puts them in a source checkout of comshift.

    Raises:
        ComshiftInputError: The plugins are not there (one line naming what to build).
    """
    given = plugin_dir if plugin_dir is not None else os.environ.get(PLUGINS_ENV) or None
    where = Path(given) if given is not None else _CHECKOUT_PLUGINS
    missing = [lib for lib, _, _ in PLUGINS.values()
               if not (where / f"lib{lib}{_SUFFIX}").is_file()]
    if missing:
        how = f"{PLUGINS_ENV}={where}" if given is not None else f"{PLUGINS_ENV} unset"
        raise ComshiftInputError(
            f"DDS security: Cyclone DDS security plugins not found ({how}; missing "
            f"{', '.join(f'lib{m}{_SUFFIX}' for m in missing)}): build Cyclone DDS "
            f"{CYCLONEDDS_VERSION} with security by {BUILD_COMMAND}")
    return where


def cyclone_has_security() -> bool:
    """Whether the libddsc the ``cyclonedds`` binding loads is built with DDS Security.

    The PyPI wheel's is not (``-DENABLE_SECURITY=off``): it exports none of the
    ``DDS_Security_*`` functions the plugins need, and rejects a ``<Security>`` element.
    """
    from cyclonedds.__library__ import library_path

    lib = ctypes.CDLL(str(library_path))
    return hasattr(lib, "DDS_Security_Exception_set")


def check_cyclone_security() -> None:
    """Raise a one-line :class:`ComshiftInputError` unless :func:`cyclone_has_security`."""
    if not cyclone_has_security():
        from cyclonedds.__library__ import library_path

        raise ComshiftInputError(
            f"DDS security: the cyclonedds Python binding in use ({library_path}) is built "
            f"without DDS Security (the PyPI wheel is); build Cyclone DDS {CYCLONEDDS_VERSION} "
            f"with security and the binding by {BUILD_COMMAND}")


def security_xml(dir: Path, name: str, plugin_dir: Path | None = None) -> str:
    """The ``<Security>`` element for Cyclone's ``<Domain>``: participant ``name`` of ``dir``.

    Loads the three plugins from :func:`find_plugins` (``plugin_dir`` or the environment) by
    absolute path and points at the participant's files with ``file:`` URIs.

    Raises:
        ComshiftInputError: No such participant in ``dir`` (or a file missing), or no plugins.
    """
    base = Path(dir).resolve()
    files = {
        "ca": base / "ca.pem", "governance": base / "governance.p7s",
        "cert": base / name / "cert.pem", "key": base / name / "key.pem",
        "permissions": base / name / "permissions.p7s",
    }
    if not _NAME.match(str(name)) or not (base / name).is_dir():
        raise ComshiftInputError(f"DDS security: {base} has no participant {name!r} (make it "
                                 "with: comshift dds-security init DIR --names ...)")
    for path in files.values():
        if not path.is_file():
            raise ComshiftInputError(f"{path}: missing (make the folder again with: comshift "
                                     "dds-security init DIR --force)")
    plugins = find_plugins(plugin_dir)

    def lib(kind: str) -> str:
        stem, init, fini = PLUGINS[kind]
        path = str(plugins.resolve() / f"lib{stem}{_SUFFIX}")
        return (f"<Library path={quoteattr(path)} initFunction={quoteattr(init)} "
                f"finalizeFunction={quoteattr(fini)}/>")

    def uri(key: str) -> str:
        return escape(f"file:{files[key]}")

    return (
        "<Security>"
        f"<Authentication>{lib('Authentication')}"
        f"<IdentityCA>{uri('ca')}</IdentityCA>"
        f"<IdentityCertificate>{uri('cert')}</IdentityCertificate>"
        f"<PrivateKey>{uri('key')}</PrivateKey>"
        "</Authentication>"
        f"<AccessControl>{lib('AccessControl')}"
        f"<PermissionsCA>{uri('ca')}</PermissionsCA>"
        f"<Governance>{uri('governance')}</Governance>"
        f"<Permissions>{uri('permissions')}</Permissions>"
        "</AccessControl>"
        f"<Cryptographic>{lib('Cryptographic')}</Cryptographic>"
        "</Security>"
    )


def with_security(base: str | None, element: str) -> str:
    """Cyclone's configuration ``base`` with ``element`` (a ``<Security>``) in its ``<Domain>``.

    Args:
        base: Cyclone XML with one ``<Domain ...>...</Domain>`` (as
            :func:`comshift.flight.dds.loopback_config`); None: Cyclone's default, that is
            ``$CYCLONEDDS_URI`` if set (Cyclone merges the comma-separated sources) and a
            ``<Domain id="any">`` holding only ``element``.
        element: The ``<Security>`` element (:func:`security_xml`).

    Raises:
        ComshiftInputError: ``base`` has no single ``</Domain>``, or has a ``<Security>``.
    """
    if base is None:
        xml = ('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any">'
               f"{element}</Domain></CycloneDDS>")
        uri = os.environ.get("CYCLONEDDS_URI", "").strip()
        return f"{uri},{xml}" if uri else xml
    if base.count("</Domain>") != 1:
        raise ComshiftInputError("DDS security: the Cyclone configuration has no single "
                                 "</Domain> to put the <Security> element in")
    if "<Security" in base:
        raise ComshiftInputError("DDS security: the Cyclone configuration has a <Security> "
                                 "element already")
    return base.replace("</Domain>", f"{element}</Domain>")


def secure_config(dir: Path, name: str, base: str | None = None,
                  plugin_dir: Path | None = None) -> str:
    """Cyclone's configuration ``base`` secured as participant ``name`` of ``dir``.

    For ``comshift.flight.dds.participant(domain_id, secure_config(dir, name, base))``: checks
    first that the ``cyclonedds`` binding in use has DDS Security (a one-line error naming the
    build otherwise, where Cyclone itself would only say "Security: unknown element").

    Args:
        dir: A folder of :func:`init_security`.
        name: The participant (its folder in ``dir``).
        base: See :func:`with_security` (None: Cyclone's default configuration).
        plugin_dir: See :func:`find_plugins`.

    Raises:
        ComshiftInputError: No such participant or file, no plugins, a binding without
            security, or a ``base`` it cannot extend.
    """
    element = security_xml(dir, name, plugin_dir)
    check_cyclone_security()
    return with_security(base, element)
