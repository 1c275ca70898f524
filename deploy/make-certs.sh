#!/usr/bin/env bash
# Makes a certificate authority, a certificate per swarm member, and the zenoh configs
# that use them: TLS with mutual authentication, and an access-control list on the
# router that lets only these members publish or subscribe on the swarm's keys.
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
  sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'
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
for m in "$@"; do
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
// The swarm's router: TLS only, client certificates required, and only the members
// below may put, subscribe, query or reply on cvt/$swarm/**; everything else is denied.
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
    rules: [{
      id: "swarm",
      messages: ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                 "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"],
      flows: ["egress", "ingress"],
      permission: "allow",
      key_exprs: ["cvt/$swarm/**"],
    }],
    subjects: [{ id: "members", cert_common_names: [${names%, }] }],
    policies: [{ rules: ["swarm"], subjects: ["members"] }],
  },
}
JSON
echo "certificates and zenoh configs for: $* (router $router_host) in $here"
