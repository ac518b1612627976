#!/usr/bin/env bash
# One command from a fresh Debian machine to a simulated model: installs the system
# libraries, builds ehac and runs the example RC circuit, writing rc.csv.
set -euo pipefail
cd "$(dirname "$0")"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libsundials-dev libsuitesparse-dev libclang-dev >/dev/null
cargo build --release -p ehac-cli
./target/release/ehac run examples/rc.eham --out rc.csv
