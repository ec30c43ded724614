#!/usr/bin/env bash
# The main job of tson on a fresh machine: installs what is missing, builds, and runs a demo.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh

cargo build --release --locked --quiet
tson=target/release/tson
out=${TSON_DEMO_OUT:-out/demo}
mkdir -p "$out"

echo "== The paper's Fig. 3 samples (SPEC.md §2.5): normalized radiance in the plane of incidence, on the GPU"
cat > "$out/fig3.csv" <<'CSV'
sample,theta_i,phi_i,theta_r,phi_r,sigma,k
brick,75,180,60,0,0.3524,0.0268
brick,75,180,30,0,0.3524,0.0268
brick,75,180,0,0,0.3524,0.0268
brick,75,180,30,180,0.3524,0.0268
brick,75,180,60,180,0.3524,0.0268
smooth tile,60,180,60,0,0.1064,0.3140
smooth tile,60,180,30,0,0.1064,0.3140
smooth tile,60,180,0,0,0.1064,0.3140
smooth tile,60,180,30,180,0.1064,0.3140
smooth tile,60,180,60,180,0.1064,0.3140
CSV
"$tson" --verbose eval --normalized "$out/fig3.csv"

echo
echo "== A dense grid of the brick's BRDF: 1° steps in θ, 2° in φ"
"$tson" grid --brdf --sigma 0.3524 --k 0.0268 --theta-i 0:85:86 --phi-i 180:180:1 \
  --theta-r 0:89:90 --phi-r -180:178:180 --out "$out/brick-brdf.npy"
echo
echo "Load it with: python3 -c \"import numpy; a = numpy.load('$out/brick-brdf.npy'); print(a.shape)\""
