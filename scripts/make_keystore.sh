#!/usr/bin/env bash
# Makes an SROS2-style DDS-Security keystore with openssl, for the enclaves given:
#
#   scripts/make_keystore.sh KEYSTORE \
#       --enclave /smoke_seg_node --publish '*' --subscribe '*' \
#       --enclave /smoke_seg_play --publish 'rt/camera/*'
#
# Topics are DDS topic names (ROS topic /a/b is rt/a/b; services rq/...Request, rr/...Reply),
# comma-separated, with fnmatch wildcards. Each enclave gets publish and subscribe rights on its
# lists, plus what every ROS 2 node creates (publish ros_discovery_info, rt/rosout,
# rt/parameter_events and service replies rr/*; subscribe ros_discovery_info, rt/clock,
# rt/parameter_events and service requests rq/*), and nothing else (default DENY).
#
# Layout (what ROS_SECURITY_KEYSTORE points at; the node reads enclaves/<enclave>/):
#   public/ca.cert.pem          the CA's certificate (identity and permissions CA, as SROS2 does)
#   private/ca.key.pem          the CA's key (keep it off the robot)
#   enclaves/governance.xml     domain rules: authentication required, join access control,
#                               every topic access-controlled; discovery, liveliness and every
#                               topic's submessages (metadata_protection_kind, which covers the
#                               payload) ENCRYPTed, RTPS messages signed. data_protection_kind
#                               (payload-only encryption) is NONE: RustDDS 0.15 drops fragmented
#                               samples (every image) under it, measured here.
#   enclaves/<enclave>/         identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s,
#                               cert.pem (CN=<enclave>), key.pem, permissions.xml, permissions.p7s
# The .p7s files are S/MIME (PKCS#7) signatures by the CA, made with `openssl smime -sign -text`.
# An existing keystore is reused: its CA signs the new enclaves; an existing enclave is remade.
set -euo pipefail
usage() { sed -n '2,8p' "$0" >&2; exit 2; }
[ $# -ge 1 ] || usage
ks=$1; shift
enclaves=(); pubs=(); subs=()
while [ $# -gt 0 ]; do
  case $1 in
    --enclave) enclaves+=("${2:?--enclave needs a name}"); pubs+=(""); subs+=(""); shift ;;
    --publish) [ ${#enclaves[@]} -gt 0 ] || usage; pubs[${#pubs[@]}-1]=${2:?}; shift ;;
    --subscribe) [ ${#enclaves[@]} -gt 0 ] || usage; subs[${#subs[@]}-1]=${2:?}; shift ;;
    *) usage ;;
  esac
  shift
done
[ ${#enclaves[@]} -gt 0 ] || usage
command -v openssl >/dev/null || { echo "make_keystore: openssl is missing (apt-get install openssl)" >&2; exit 1; }
mkdir -p "$ks/public" "$ks/private" "$ks/enclaves"
ca_cert=$ks/public/ca.cert.pem; ca_key=$ks/private/ca.key.pem
ec=(-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes)
if [ ! -f "$ca_cert" ]; then
  openssl req -x509 "${ec[@]}" -keyout "$ca_key" -out "$ca_cert" -days 3650 -subj "/CN=smoke_seg keystore CA" 2>/dev/null
  chmod 600 "$ca_key"
fi
sign() { openssl smime -sign -in "$1" -text -out "$2" -signer "$ca_cert" -inkey "$ca_key"; }

cat > "$ks/enclaves/governance.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
sign "$ks/enclaves/governance.xml" "$ks/enclaves/governance.p7s"

# <publish> or <subscribe> with the comma-separated topics of $2 (nothing when empty)
rule() {
  [ -n "$2" ] || return 0
  local t list
  IFS=, read -r -a list <<<"$2"
  printf '        <%s>\n          <topics>\n' "$1"
  for t in "${list[@]}"; do printf '            <topic>%s</topic>\n' "$t"; done
  printf '          </topics>\n        </%s>\n' "$1"
}
now=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S); until=$(date -u -d '+10 years' +%Y-%m-%dT%H:%M:%S)
for i in "${!enclaves[@]}"; do
  name=${enclaves[$i]}; [[ $name == /* ]] || name=/$name
  dir=$ks/enclaves/${name#/}
  mkdir -p "$dir"
  openssl req "${ec[@]}" -keyout "$dir/key.pem" -out "$dir/req.pem" -subj "/CN=${name//\//\\/}" 2>/dev/null
  openssl x509 -req -in "$dir/req.pem" -CA "$ca_cert" -CAkey "$ca_key" -out "$dir/cert.pem" -days 3650 \
    -set_serial "$(date +%s%N | cut -c1-18)" 2>/dev/null
  rm "$dir/req.pem"; chmod 600 "$dir/key.pem"
  cat > "$dir/permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${name}">
      <subject_name>CN=${name}</subject_name>
      <validity><not_before>${now}</not_before><not_after>${until}</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
$(rule publish "ros_discovery_info,rt/rosout,rt/parameter_events,rr/*${pubs[$i]:+,${pubs[$i]}}")
$(rule subscribe "ros_discovery_info,rt/clock,rt/parameter_events,rq/*${subs[$i]:+,${subs[$i]}}")
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  cp "$ca_cert" "$dir/identity_ca.cert.pem"
  cp "$ca_cert" "$dir/permissions_ca.cert.pem"
  cp "$ks/enclaves/governance.p7s" "$dir/governance.p7s"
  echo "enclave $name: $dir (publish: ${pubs[$i]:-nothing}; subscribe: ${subs[$i]:-nothing})"
done
