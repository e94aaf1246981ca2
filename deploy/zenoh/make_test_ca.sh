#!/usr/bin/env bash
# Make a throw-away certificate authority and one certificate per covnav bus identity.
#
#   deploy/zenoh/make_test_ca.sh DIR [ROUTER_HOST ...]
#
# DIR gets ca.pem (the CA certificate; its key is deleted at the end), and for each identity
# <name>.pem + <name>-key.pem (EC P-256, PKCS#8), CN=<name>, plus <name>.json5: the zenoh config
# fragment a service joins the router with (COVNAV_ZENOH_CONFIG=DIR/<name>.json5). The router's
# certificate names localhost, 127.0.0.1 and every ROUTER_HOST (a DNS name or an IPv4 address) so
# that clients can verify the name they connect to. Keys are secrets: DIR is made 0700, keys 0600;
# never commit them (deploy/zenoh/certs/ is git-ignored). For testing only: a real deployment
# keeps its CA key offline and issues certificates from it.
set -euo pipefail

if [[ $# -lt 1 ]]; then
    echo "usage: $0 DIR [ROUTER_HOST ...]" >&2
    exit 2
fi
dir=$1
shift
command -v openssl >/dev/null || { echo "$0: openssl is not installed" >&2; exit 1; }

# One identity per service that joins the bus, plus the people who command the robot.
identities=(sim perception localizer cpp_planner local_planner coverage_tracker executive
            navigation recorder operator)
days=30

mkdir -p "$dir"
chmod 700 "$dir"
dir=$(cd "$dir" && pwd)
umask 077

openssl req -x509 -new -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days "$days" \
    -subj "/CN=covnav test CA" -keyout "$dir/ca-key.pem" -out "$dir/ca.pem" 2>/dev/null

issue() {  # issue NAME SUBJECT_ALT_NAMES
    local name=$1 san=$2
    openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
        -subj "/CN=$name" -keyout "$dir/$name-key.pem" -out "$dir/$name.csr" 2>/dev/null
    openssl x509 -req -in "$dir/$name.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca-key.pem" \
        -CAcreateserial -days "$days" -out "$dir/$name.pem" \
        -extfile <(printf 'basicConstraints=CA:FALSE\nkeyUsage=digitalSignature\n%s\n' "$san") \
        2>/dev/null
    rm "$dir/$name.csr"
}

san="subjectAltName=DNS:localhost,IP:127.0.0.1"
for host in "$@"; do
    if [[ $host =~ ^[0-9.]+$ ]]; then san+=",IP:$host"; else san+=",DNS:$host"; fi
done
issue router "$san
extendedKeyUsage=serverAuth"

for name in "${identities[@]}"; do
    issue "$name" "extendedKeyUsage=clientAuth"
    cat > "$dir/$name.json5" <<JSON
// covnav bus identity "$name": COVNAV_ZENOH_CONFIG=$dir/$name.json5
{
  transport: {
    link: {
      tls: {
        root_ca_certificate: "$dir/ca.pem",
        connect_certificate: "$dir/$name.pem",
        connect_private_key: "$dir/$name-key.pem",
        enable_mtls: true,  // present the certificate above to the router
      },
    },
  },
}
JSON
done

rm -f "$dir/ca-key.pem" "$dir/ca.srl"
chmod 644 "$dir"/*.pem "$dir"/*.json5
chmod 600 "$dir"/*-key.pem
echo "CA and certificates for: router ${identities[*]} in $dir"
