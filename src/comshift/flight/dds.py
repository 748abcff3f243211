"""Cyclone DDS set-up for the flight runtime: domain id, configuration, participant and QoS.

The domain id comes from ``ROS_DOMAIN_ID`` as in ROS 2 (unset or empty: 0). The configuration
is Cyclone DDS XML; :func:`loopback_config` keeps all traffic on the loopback interface (for SITL
and the tests, and for a bridge agent on the same computer): no multicast, discovery by unicast
to 127.0.0.1 on the standard RTPS ports of participant indices ``0..max_participants``, which is
where Cyclone DDS, Fast DDS (PX4's MicroXRCEAgent) and ROS 2 nodes on the same host listen.

QoS: PX4's bridge writes ``fmu/out`` topics best effort / transient local / keep last and reads
``fmu/in`` topics best effort / volatile (``src/modules/uxrce_dds_client/utilities.hpp``); the
profiles here match both and pin the data representation to XCDR1, the CDR ROS 2 and PX4 use.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping

from cyclonedds.core import DDSException
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.qos import Policy, Qos

from comshift.errors import ComshiftInputError

#: Largest domain id ROS 2 allows (RTPS ports must stay below 65536).
MAX_DOMAIN_ID = 232

# Domains created by this process, by id, with the configuration they were made with: Cyclone
# DDS allows one Domain object per id and process, and it must outlive its participants.
_DOMAINS: dict[int, tuple[Domain, str | None]] = {}


def domain_id_from_env(environ: Mapping[str, str] | None = None) -> int:
    """The DDS domain id from ``ROS_DOMAIN_ID`` (ROS 2's rule): unset or blank -> 0.

    Raises:
        ValueError: The variable is not an integer in [0, 232].
    """
    env = os.environ if environ is None else environ
    raw = env.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID={raw!r} is not an integer") from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID={value} is outside [0, {MAX_DOMAIN_ID}]")
    return value


#: eProsima's RTPS vendor id (Fast DDS: PX4's MicroXRCEAgent, ROS 2's default RMW), as Cyclone
#: DDS spells vendor ids (0x010f = 1.15).
VENDOR_EPROSIMA = "1.15"


def compatibility_config() -> str:
    """Cyclone DDS XML that lets comshift match Fast DDS 2.x and 3.x peers out of the box.

    ``<Compatibility><IgnoreTypeInformation>`` with eProsima's vendor id: Cyclone matches the
    endpoints of Fast DDS participants by type name and QoS, as DDS did before XTypes, and ignores
    the type information they announce. Fast DDS 3 (ROS 2 Kilted) announces a type object for
    every message with a fixed-size array that Cyclone refuses ("invalid type object"), so none of
    PX4's topics with arrays would ever match; Fast DDS 2 (ROS 2 Jazzy, MicroXRCEAgent v2.4)
    matches either way. comshift's message types equal px4_msgs' by construction and are tested
    byte for byte (``tests/test_flight_px4_msgs.py``), which is what the type information would
    otherwise have checked. Put first in :func:`comshift.flight.link.dds_config`, so a user's
    XML overrides it with a vendor list of its own, e.g. ``<IgnoreTypeInformation>1.1
    </IgnoreTypeInformation>`` (RTI's only: Fast DDS's type information checked again). An empty
    element does not: Cyclone skips empty elements when it merges a list, so 1.15 stays, and it
    accepts no "none" (only vendor ids it knows).

    Returns:
        The XML, one element of a Cyclone configuration list.
    """
    return ('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><Compatibility>'
            f"<IgnoreTypeInformation>{VENDOR_EPROSIMA}</IgnoreTypeInformation>"
            "</Compatibility></Domain></CycloneDDS>")


def loopback_config(max_participants: int = 20, interface: str = "lo") -> str:
    """Cyclone DDS XML that binds to the loopback interface only.

    Multicast is off, so discovery goes by unicast to 127.0.0.1, to the ports of participant
    indices 0..``max_participants`` (each participant on the host takes the lowest free index).

    Args:
        max_participants: Highest participant index probed; at least the number of DDS
            participants (processes) on the host in this domain.
        interface: The loopback interface's name (``lo`` on Linux, ``lo0`` on macOS).

    Returns:
        The XML, to pass to :func:`participant`.
    """
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any">'
        f'<General><Interfaces><NetworkInterface name="{interface}"/></Interfaces>'
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{int(max_participants)}</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
        "</Domain></CycloneDDS>"
    )


def participant(domain_id: int | None = None, config: str | None = None) -> DomainParticipant:
    """A DomainParticipant on ``domain_id`` with the Cyclone DDS configuration ``config``.

    Args:
        domain_id: DDS domain; None takes :func:`domain_id_from_env`.
        config: Cyclone DDS XML (or a ``file://`` URI); None uses Cyclone's default (its
            ``CYCLONEDDS_URI``).

    Raises:
        ValueError: The domain exists in this process already with another configuration.
        ComshiftInputError: Cyclone DDS refuses the configuration.
    """
    did = domain_id_from_env() if domain_id is None else int(domain_id)
    if not 0 <= did <= MAX_DOMAIN_ID:
        raise ValueError(f"DDS domain id {did} is outside [0, {MAX_DOMAIN_ID}]")
    known = _DOMAINS.get(did)
    if known is None:
        with tempfile.TemporaryFile() as said:  # Cyclone writes its reason to fd 2
            saved = os.dup(2)
            os.dup2(said.fileno(), 2)
            try:
                _DOMAINS[did] = (Domain(did, config), config)
                failed = None
            except DDSException as exc:
                failed = exc
            finally:
                os.dup2(saved, 2)
                os.close(saved)
            said.seek(0)
            text = said.read().decode(errors="replace")
        if failed is not None:
            why = " ".join(re.sub(r"^\S+ \[\d+\] +\S+: ", "", line)  # stamp [domain] proc:
                           for line in text.splitlines()[:2])
            raise ComshiftInputError(
                "Cyclone DDS refused its configuration (comshift's, $CYCLONEDDS_URI, "
                f"dds_config, security): {why or failed}")
        if text:
            os.write(2, text.encode())  # warnings of a domain that did start: as they were
    elif known[1] != config:
        raise ValueError(f"DDS domain {did} is already open here with another configuration")
    return DomainParticipant(did)


def reader_qos(depth: int = 1) -> Qos:
    """QoS for reading PX4's ``fmu/out`` topics (and for PX4's side reading ``fmu/in``)."""
    return Qos(
        Policy.Reliability.BestEffort,
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def writer_qos(depth: int = 1, transient_local: bool = False) -> Qos:
    """QoS for writing ``fmu/in`` topics; ``transient_local`` as PX4 writes ``fmu/out`` (SITL)."""
    return Qos(
        Policy.Reliability.BestEffort,
        Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
