"""``comshift dds-security``: DDS Security files for the flight link, and Cyclone's XML for them."""

from __future__ import annotations

import argparse
from pathlib import Path

from comshift.errors import ComshiftInputError

HELP = """\
DDS Security (OMG DDS Security through Cyclone DDS's plugins) for `comshift fly` and
`comshift sitl`: authenticated participants only, access control per topic, everything encrypted.
`init` writes a CA, an identity per participant, the governance document and a permissions
document per participant (signed S/MIME by the CA) into a new folder. Roles: node (publishes
fmu/in, subscribes to fmu/out), vehicle (the reverse), observer (subscribes to both). The PyPI
cyclonedds wheel has no security: build Cyclone DDS with it by interop/security/build_plugins.sh
(docs/dds-security.md). Until the flight configuration names the folder, run each process
with CYCLONEDDS_URI=file://$PWD/NAME.xml (from `xml DIR NAME --config loopback`) and
`interfaces: default`.
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``dds-security`` command group."""
    p = sub.add_parser("dds-security", help="DDS Security files (CA, identities, permissions)",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    psub = p.add_subparsers(dest="dds_security_command", metavar="ACTION")
    psub.required = True

    init = psub.add_parser("init", help="write a CA, identities, governance and permissions")
    init.add_argument("dir", metavar="DIR", help="the folder to create")
    init.add_argument("--names", default="node,vehicle", metavar="NAME[:ROLE],...",
                      help="participants (default node,vehicle); roles node, vehicle, observer; "
                      "a name alone is its role")
    init.add_argument("--domain", type=int, metavar="ID",
                      help="DDS domain granted (default ROS_DOMAIN_ID, else 0)")
    init.add_argument("--days", type=int, default=3650, metavar="N",
                      help="validity of certificates and permissions (default 3650)")
    init.add_argument("--force", action="store_true", help="replace an existing DIR")
    init.set_defaults(func=_init)

    xml = psub.add_parser("xml", help="print the <Security> element of a participant")
    xml.add_argument("dir", metavar="DIR")
    xml.add_argument("name", metavar="NAME")
    xml.add_argument("--plugins", metavar="DIR",
                     help="folder of libdds_security_*.so (default $COMSHIFT_DDS_SECURITY_PLUGINS)")
    xml.add_argument("--config", choices=("loopback", "default"),
                     help="print a whole Cyclone configuration instead, for CYCLONEDDS_URI: "
                     "comshift's loopback one (interfaces: loopback) or Cyclone's default, "
                     "with the <Security> element")
    xml.set_defaults(func=_xml)

    check = psub.add_parser("check", help="whether the cyclonedds in use can do DDS Security")
    check.add_argument("--plugins", metavar="DIR", help="as for xml")
    check.set_defaults(func=_check)


def _init(args: argparse.Namespace) -> int:
    from comshift.flight.dds import domain_id_from_env
    from comshift.flight.security import init_security

    if args.domain is None:
        try:
            domain = domain_id_from_env()
        except ValueError as exc:
            raise ComshiftInputError(str(exc)) from None
    else:
        domain = args.domain
    names = [n for n in args.names.split(",") if n.strip()]
    roles = init_security(Path(args.dir), names, domain, force=args.force, valid_days=args.days)
    who = ", ".join(f"{n} ({r})" for n, r in roles.items())
    print(f"DDS security for domain {domain} in {args.dir}: {who}")
    return 0


def _xml(args: argparse.Namespace) -> int:
    from comshift.flight.security import security_xml, with_security

    element = security_xml(Path(args.dir), args.name, Path(args.plugins) if args.plugins else None)
    if args.config is None:
        print(element)
        return 0
    from comshift.flight.dds import loopback_config

    base = (loopback_config() if args.config == "loopback" else
            '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"></Domain></CycloneDDS>')
    print(with_security(base, element))
    return 0


def _check(args: argparse.Namespace) -> int:
    from cyclonedds.__library__ import library_path

    from comshift.flight.security import check_cyclone_security, find_plugins

    plugins = find_plugins(Path(args.plugins) if args.plugins else None)
    check_cyclone_security()
    print(f"DDS Security available: libddsc {library_path}, plugins in {plugins}")
    return 0
