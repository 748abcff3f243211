"""Flight configurations that would switch safety off or crash the node: one line, exit 2.

And the Cyclone DDS configuration a user gives (``$CYCLONEDDS_URI``, ``dds_config``) reaching
Cyclone for real: a discovery tag set there keeps two processes apart.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import pytest

from comshift.cli import main
from comshift.flight.config import FlightConfig
from comshift.flight.supervisor import SupervisorConfig


@pytest.mark.parametrize(("text", "needle"), [
    ("domain_id: true", "domain_id"),  # a bool is no domain
    ("domain_id: 1.5", "domain_id"),
    ('namespace: "9uav"', "namespace"),  # rt/9uav/... is no valid topic name
    ('namespace: "a/b"', "namespace"),
    ("motors: {index: [8, 9, 10, 11, 4, 5, 6, 7]}", "0..7"),  # EscStatus has 8 ESCs
    ("servo: {index: 8}", "servo.index"),
    ("servo: {tilt_min_deg: -1.0e308, tilt_max_deg: 1.0e308}", "tilt_min_deg"),
    ("servo: {tilt_max_deg: .nan}", "tilt_max_deg"),
    ("rate_hz: 1", "rate_hz"),
    ("supervisor: {odometry_timeout_s: 1.0e9}", "odometry_timeout_s"),
    ("supervisor: {max_tilt_deg: 180}", "max_tilt_deg"),
    ("supervisor: {max_rate_rad_s: 1.0e300}", "max_rate_rad_s"),
    ("supervisor: {max_position_error_m: .inf}", "max_position_error_m"),
    ("supervisor: {nosuch_s: 1}", "nosuch_s"),
    ("supervisor: {disable: [everything]}", "disable"),
    ("dds_config: no-such.xml", "no such file"),
    ("security: {dir: sec}", "security.name"),
    ("interfaces: wifi", "interfaces"),
])
def test_a_bad_flight_config_is_one_line_and_exit_2(tmp_path, capsys, text, needle):
    bad = tmp_path / "flight.yaml"
    bad.write_text(text + "\n")
    assert main(["fly", "hover", "--config", str(bad), "--dry-run", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


@pytest.mark.parametrize(("sets", "needle"), [
    (["control_rate_hz=1"], "control_rate_hz"),  # a plan at 1 Hz is no flight
    (["controller.mass.total_kg=1.0e308"], "mass"),
    (["controller.rotor.omega_max_rad_s=100"], "hover"),  # cannot lift itself with a margin
    (["duration_s=1.0e9"], "duration"),
])
def test_a_plan_or_parameters_that_cannot_fly_are_refused(tmp_path, capsys, sets, needle):
    argv = ["fly", "hover", "--dry-run", "--quiet", "--out", str(tmp_path / "o")]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "o").exists()


def test_every_default_threshold_passes_its_own_range():
    """Each default, given explicitly, validates (a range tightened past a default is a bug)."""
    d = SupervisorConfig()
    given = {k: getattr(d, k) for k in SupervisorConfig.model_fields if k != "disable"}
    assert SupervisorConfig.from_mapping(given) == d
    FlightConfig.model_validate(FlightConfig().model_dump())


# ----------------------------------------------------------------------------- Cyclone's config
LISTEN = textwrap.dedent("""
    import sys, time
    from comshift.flight.config import FlightConfig
    from comshift.flight.link import Endpoints
    from comshift.flight import px4_msgs as msg
    role = sys.argv[1]
    if role == "write":
        io = Endpoints(FlightConfig(), (), ("vehicle_status",))
        for _ in range(800):
            io.write("vehicle_status", msg.VehicleStatus(timestamp=1, nav_state=14))
            time.sleep(0.01)
    else:
        io = Endpoints(FlightConfig(), ("vehicle_status",), ())
        t_end, got = time.monotonic() + 4.0, 0
        while time.monotonic() < t_end:
            got += len(io.valid("vehicle_status"))
            time.sleep(0.01)
        print(got)
""")


def _tagged(tag_writer: str, tag_reader: str) -> int:
    pytest.importorskip("cyclonedds")
    base = {**os.environ, "ROS_DOMAIN_ID": str(150 + os.getpid() % 50)}

    def env(tag):
        return {**base, "CYCLONEDDS_URI": "<CycloneDDS><Domain><Discovery><Tag>" + tag
                + "</Tag></Discovery></Domain></CycloneDDS>"}
    w = subprocess.Popen([sys.executable, "-c", LISTEN, "write"], env=env(tag_writer),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        r = subprocess.run([sys.executable, "-c", LISTEN, "read"], env=env(tag_reader),
                           capture_output=True, text=True, timeout=60)
    finally:
        w.kill()
        w.wait()
    assert r.returncode == 0, r.stderr
    return int(r.stdout.strip())


def test_cyclonedds_uri_is_honoured_a_discovery_tag_separates_processes():
    assert _tagged("comshift_a", "comshift_a") > 0
    assert _tagged("comshift_a", "comshift_b") == 0


def test_a_broken_cyclonedds_uri_is_one_line(tmp_path):
    pytest.importorskip("cyclonedds")
    env = {**os.environ, "CYCLONEDDS_URI": "<CycloneDDS><Domain><NoSuchElement/></Domain>"
           "</CycloneDDS>", "ROS_DOMAIN_ID": str(200 + os.getpid() % 30)}
    cfg = tmp_path / "flight.yaml"
    cfg.write_text("wait_for_vehicle_s: 1.0\n")
    proc = subprocess.run([sys.executable, "-m", "comshift", "fly", "hover", "--config",
                           str(cfg), "--dry-run", "--quiet", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "CYCLONEDDS_URI" in lines[0], lines


# ----------------------------------------------------------------------------- Fast DDS peers
EFFECTIVE = textwrap.dedent("""
    import sys
    from cyclonedds.domain import Domain
    from comshift.flight.config import FlightConfig
    from comshift.flight.link import dds_config
    cfg = FlightConfig(interfaces=sys.argv[1], dds_config=sys.argv[2] or None)
    trace = ('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><Tracing>'
             '<Category>config</Category><OutputFile>' + sys.argv[3] + '</OutputFile>'
             '</Tracing></Domain></CycloneDDS>')
    Domain(int(sys.argv[4]), dds_config(cfg) + "," + trace)
""")


def _effective_ignore_type_information(tmp_path, interfaces: str, uri: str = "",
                                       user_file: str = "") -> str:
    """What Cyclone DDS itself reports for Compatibility/IgnoreTypeInformation (config trace)."""
    pytest.importorskip("cyclonedds")
    trace = tmp_path / f"trace-{interfaces}-{bool(uri)}-{bool(user_file)}.log"
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    if uri:
        env["CYCLONEDDS_URI"] = uri
    r = subprocess.run([sys.executable, "-c", EFFECTIVE, interfaces, user_file, str(trace),
                        str(100 + os.getpid() % 100)], env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    found = re.findall(r"Domain/Compatibility/IgnoreTypeInformation/#text: ?(\S*) \{",
                       trace.read_text())
    assert len(found) == 1, trace.read_text()[-2000:]
    return found[0]


def test_comshift_ignores_fast_dds_type_information_by_default():
    """Fast DDS 3 (ROS 2 Kilted) type objects of fixed arrays never match in Cyclone without it
    (interop/tests/test_ros2.py proves both ways); first in the list, for both interfaces."""
    from comshift.flight.dds import VENDOR_EPROSIMA, compatibility_config
    from comshift.flight.link import dds_config

    assert VENDOR_EPROSIMA == "1.15"  # 0x010f, the RTPS vendor id of eProsima (Fast DDS)
    for interfaces in ("loopback", "default"):
        parts = dds_config(FlightConfig(interfaces=interfaces), environ={}).split(",")
        assert parts[0] == compatibility_config(), interfaces
        assert "<IgnoreTypeInformation>1.15</IgnoreTypeInformation>" in parts[0]
    env = {"CYCLONEDDS_URI": "file:///etc/user.xml"}
    parts = dds_config(FlightConfig(interfaces="default"), environ=env).split(",")
    assert parts == [compatibility_config(), "file:///etc/user.xml"]


def test_cyclone_applies_comshifts_compatibility_and_a_user_overrides_it(tmp_path):
    assert _effective_ignore_type_information(tmp_path, "loopback") == "1.15"
    assert _effective_ignore_type_information(tmp_path, "default") == "1.15"
    user = ('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><Compatibility>'
            "<IgnoreTypeInformation>1.1</IgnoreTypeInformation></Compatibility></Domain>"
            "</CycloneDDS>")
    assert _effective_ignore_type_information(tmp_path, "default", uri=user) == "1.1"
    f = tmp_path / "user.xml"
    f.write_text(user.replace("1.1<", "1.3<"))
    assert _effective_ignore_type_information(tmp_path, "loopback", uri=user,
                                              user_file=str(f)) == "1.3"
    # an empty element takes nothing back (Cyclone skips it when it merges): the documented way
    # to check Fast DDS's type information again is a vendor list of one's own, as above
    empty = user.replace("1.1<", "<")
    assert "<IgnoreTypeInformation></IgnoreTypeInformation>" in empty
    assert _effective_ignore_type_information(tmp_path, "loopback", uri=empty) == "1.15"
