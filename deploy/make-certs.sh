#!/usr/bin/env bash
# Makes a certificate authority, a certificate per swarm member, and the zenoh configs
# that use them: TLS with mutual authentication, and an access-control list on the
# router that lets these members hear the swarm and each speak only on its own topics:
#   robot-<id>   on cvt/SWARM/robot/<id> and cvt/SWARM/tile/** (beacons)
#   sensor-<id>  on cvt/SWARM/sensor/<id>
#   sensors      on cvt/SWARM/sensor/*        observer     on cvt/SWARM/light
# and each on cvt/SWARM/alive/<name>. (The same table as bus_transport::acl, which
# tests/security.rs checks against a live router.)
#
#   deploy/make-certs.sh OUT_DIR SWARM ROUTER_HOST MEMBER...
#   deploy/make-certs.sh certs lab router.lab robot-0 robot-1 robot-2 robot-3 sensors observer
#
# Writes OUT_DIR/ca.pem (and ca.key: keep it offline), router.{pem,key,json5}, and for
# each member NAME.{pem,key,json5}. Copy ca.pem and a member's three files to its host:
#   sim-harness router --listen tls/0.0.0.0:7448 --zenoh-config certs/router.json5
#   agent ... --transport zenoh --zenoh-mode client --connect tls/router.lab:7448 \
#     --zenoh-config certs/robot-0.json5 --swarm lab
# The certificate's common name is the member's name, which the ACL matches.
set -euo pipefail
if [ $# -lt 4 ]; then
  sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
out=$1 swarm=$2 router_host=$3
shift 3
mkdir -p "$out"
cd "$out"
days=365
openssl ecparam -name prime256v1 -genkey -noout -out ca.key 2>/dev/null
openssl req -x509 -new -key ca.key -sha256 -days "$days" -subj "/CN=cvt swarm $swarm CA" -out ca.pem \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign"
leaf() { # NAME SAN
  openssl ecparam -name prime256v1 -genkey -noout -out "$1.ec" 2>/dev/null
  openssl pkcs8 -topk8 -nocrypt -in "$1.ec" -out "$1.key" && rm "$1.ec"
  openssl req -new -key "$1.key" -subj "/CN=$1" -out "$1.csr"
  printf 'subjectAltName=%s\nextendedKeyUsage=serverAuth,clientAuth\nkeyUsage=critical,digitalSignature\n' "$2" > "$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days "$days" -sha256 \
    -extfile "$1.ext" -out "$1.pem" 2>/dev/null
  rm "$1.csr" "$1.ext"
}
leaf router "DNS:$router_host,DNS:localhost,IP:127.0.0.1"
here=$(pwd)
names=""
speak_rules="" speak_subjects="" speak_policies=""
k=0
for m in "$@"; do
  case "$m" in
    robot-[0-9]*) own="cvt/$swarm/robot/${m#robot-}\", \"cvt/$swarm/tile/**" ;;
    sensor-[0-9]*) own="cvt/$swarm/sensor/${m#sensor-}" ;;
    sensors) own="cvt/$swarm/sensor/*" ;;
    observer) own="cvt/$swarm/light" ;;
    *) echo "member $m is none of robot-<id>, sensor-<id>, sensors, observer" >&2; exit 2 ;;
  esac
  speak_rules="$speak_rules
      { id: \"speak-$k\", messages: [\"put\", \"delete\", \"declare_queryable\", \"reply\", \"liveliness_token\"],
        flows: [\"ingress\"], permission: \"allow\", key_exprs: [\"$own\", \"cvt/$swarm/alive/$m\"] },"
  speak_subjects="$speak_subjects
      { id: \"member-$k\", cert_common_names: [\"$m\"] },"
  speak_policies="$speak_policies
      { rules: [\"speak-$k\"], subjects: [\"member-$k\"] },"
  k=$((k + 1))
  leaf "$m" "DNS:$m"
  names="$names\"$m\", "
  cat > "$m.json5" <<JSON
// $m: a TLS client of the swarm's router (mutual authentication).
{
  scouting: { multicast: { enabled: false } },
  connect: { timeout_ms: 30000 },
  transport: {
    link: {
      tx: { lease: 3000, keep_alive: 4 },
      tls: {
        root_ca_certificate: "$here/ca.pem",
        connect_certificate: "$here/$m.pem",
        connect_private_key: "$here/$m.key",
        enable_mtls: true,
      },
    },
  },
}
JSON
done
cat > router.json5 <<JSON
// The swarm's router: TLS only, client certificates required; the members may hear
// everything on cvt/$swarm/** and each speak only on its own topics; the rest is denied.
{
  scouting: { multicast: { enabled: false } },
  transport: {
    link: {
      tx: { lease: 3000, keep_alive: 4 },
      protocols: ["tls"],
      tls: {
        root_ca_certificate: "$here/ca.pem",
        listen_certificate: "$here/router.pem",
        listen_private_key: "$here/router.key",
        enable_mtls: true,
      },
    },
  },
  access_control: {
    enabled: true,
    default_permission: "deny",
    rules: [
      { id: "hear-in", messages: ["declare_subscriber", "query", "liveliness_query", "declare_liveliness_subscriber"],
        flows: ["ingress"], permission: "allow", key_exprs: ["cvt/$swarm/**"] },
      { id: "hear-out", messages: ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                                   "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"],
        flows: ["egress"], permission: "allow", key_exprs: ["cvt/$swarm/**"] },$speak_rules
    ],
    subjects: [
      { id: "members", cert_common_names: [${names%, }] },$speak_subjects
    ],
    policies: [
      { rules: ["hear-in", "hear-out"], subjects: ["members"] },$speak_policies
    ],
  },
}
JSON
echo "certificates and zenoh configs for: $* (router $router_host) in $here"
