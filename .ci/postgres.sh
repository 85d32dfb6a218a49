#!/usr/bin/env bash
# Start a PostgreSQL server on loopback for the shared-study test; print the URL on success.
# Installs Debian's package when the server is missing. Failing here only makes that test skip.
set -u
if ! command -v pg_lsclusters >/dev/null 2>&1; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql) >/dev/null 2>&1 || exit 1
fi
cluster=$(pg_lsclusters --no-header 2>/dev/null | head -n 1)
if [ -z "$cluster" ]; then
    version=$(ls /usr/lib/postgresql | sort -V | tail -n 1)
    pg_createcluster "$version" main >/dev/null 2>&1 || exit 1
    cluster=$(pg_lsclusters --no-header | head -n 1)
fi
set -- $cluster
version=$1 name=$2 port=$3
pg_ctlcluster "$version" "$name" start >/dev/null 2>&1 || pg_ctlcluster "$version" "$name" status >/dev/null 2>&1 || exit 1
su postgres -c "psql -p $port -qtAc \"SELECT 1 FROM pg_roles WHERE rolname='ecpp'\"" | grep -q 1 \
    || su postgres -c "psql -p $port -qc \"CREATE ROLE ecpp LOGIN PASSWORD 'ecpp' CREATEDB\"" >/dev/null || exit 1
su postgres -c "psql -p $port -qtAc \"SELECT 1 FROM pg_database WHERE datname='ecpp_test'\"" | grep -q 1 \
    || su postgres -c "createdb -p $port -O ecpp ecpp_test" || exit 1
echo "postgresql://ecpp:ecpp@127.0.0.1:$port/ecpp_test"
