#!/usr/bin/env bash
# Installs what stretchcap's build and tests need on a fresh machine (Debian, as root or
# with sudo): the Rust toolchain must already be there. Safe to run again.
set -euo pipefail

need_apt=()
command -v python3 >/dev/null 2>&1 || need_apt+=(python3 python3-pip)
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
# The viewer: its JavaScript comes from the npm registry; its test drives headless Chromium.
command -v npm >/dev/null 2>&1 || need_apt+=(nodejs npm)
command -v chromium >/dev/null 2>&1 || need_apt+=(chromium)
if [ ${#need_apt[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq "${need_apt[@]}"
fi

# pyarrow: the interoperability test reads sessions with it, as a lab script would.
if ! python3 -c "import pyarrow" >/dev/null 2>&1; then
  python3 -m pip install --quiet --disable-pip-version-check pyarrow \
    || python3 -m pip install --quiet --disable-pip-version-check --break-system-packages pyarrow
fi
python3 -c "import pyarrow; print('pyarrow', pyarrow.__version__)"

# The Python package (python/: open_session, sessions, load_model; it brings numpy and
# safetensors) with DuckDB, as a lab script would use it. The tests run the package from
# the repo (PYTHONPATH), so the install is for the user's scripts and the dependencies.
REPO="$(cd "$(dirname "$0")/.." && pwd)"
pip_install() {
  python3 -m pip install --quiet --disable-pip-version-check "$@" \
    || python3 -m pip install --quiet --disable-pip-version-check --break-system-packages "$@"
}
python3 -c "import duckdb" >/dev/null 2>&1 || pip_install duckdb
# pyxdf: the export test reads XDF files as labs do.
python3 -c "import pyxdf" >/dev/null 2>&1 || pip_install pyxdf
# deltalake (delta-rs's Python binding): the archive test reads a pushed archive with it.
python3 -c "import deltalake" >/dev/null 2>&1 || pip_install deltalake
# moto's server mode: the S3-compatible server the archive's s3:// test starts itself.
python3 -c "import moto.server, flask_cors" >/dev/null 2>&1 || pip_install "moto[server]"
# schemathesis: the control API is tested against its OpenAPI document with it.
command -v schemathesis >/dev/null 2>&1 || pip_install schemathesis
pip_install "$REPO/python"
python3 -c "import duckdb, stretchcap; print('duckdb', duckdb.__version__, '+ stretchcap (python/)')"

# three.js for the viewer, pinned by viewer/web/package-lock.json, served from
# viewer/web/node_modules beside the viewer's page and script.
VIEWER="$(cd "$(dirname "$0")/.." && pwd)/viewer/web"
if [ ! -f "$VIEWER/node_modules/three/build/three.module.js" ]; then
  npm ci --prefix "$VIEWER" --no-audit --no-fund --loglevel=error
fi
node -e 'console.log("viewer: three " + require(process.argv[1] + "/node_modules/three/package.json").version)' "$VIEWER"

# cargo-fuzz for the fuzz targets in fuzz/ (scripts/fuzz.sh; .ci/run runs each a few
# seconds). libFuzzer's instrumentation needs the nightly toolchain, which this machine kind
# carries beside stable.
if rustup toolchain list 2>/dev/null | grep -q '^nightly' && ! command -v cargo-fuzz >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked --quiet
fi
command -v cargo-fuzz >/dev/null 2>&1 && cargo fuzz --version || echo "cargo-fuzz: not installed (no nightly toolchain)"
