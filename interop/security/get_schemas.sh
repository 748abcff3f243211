#!/usr/bin/env bash
# Get the OMG DDS Security 1.1 XML schemas of the governance and permissions documents, for
# tests/test_flight_security.py to validate what `comshift dds-security init` writes.
#
# Output, under interop/.cache/dds-security/xsd/ (gitignored; the schemas are OMG's, not ours):
#   governance.xsd, permissions.xsd
#
# Source, first that works:
#   COMSHIFT_SROS2_SRC   a checkout of ros2/sros2 (it ships both schemas, with OMG's DDSSEC
#                        issue notes, in sros2/sros2/policy/schemas/dds/)
#   omg.org              https://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_*.xsd,
#                        the locations the documents name in xsi:noNamespaceSchemaLocation
# The tests use $COMSHIFT_DDS_SECURITY_XSD (a folder with the two files) before this cache.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=$(cd "$here/.." && pwd)/.cache/dds-security/xsd
mkdir -p "$out"

if [[ -n ${COMSHIFT_SROS2_SRC:-} ]]; then
    for doc in governance permissions; do
        cp "$COMSHIFT_SROS2_SRC/sros2/sros2/policy/schemas/dds/$doc.xsd" "$out/$doc.xsd"
    done
    echo "schemas from $COMSHIFT_SROS2_SRC: $out"
    exit 0
fi
base=https://www.omg.org/spec/DDS-SECURITY/20170901
for doc in governance permissions; do
    curl -fsSL --max-time 60 -o "$out/$doc.xsd.part" "$base/omg_shared_ca_$doc.xsd"
    mv "$out/$doc.xsd.part" "$out/$doc.xsd"
done
echo "schemas from $base: $out"
