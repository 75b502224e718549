#!/usr/bin/env bash
# Installs everything posefree needs on Debian 12 (idempotent: re-running installs nothing new).
# Run as root or with sudo available.
set -euo pipefail

packages=(
  build-essential dpkg-dev cmake ninja-build pkg-config git python3 curl unzip  # dpkg-dev: cpack -G DEB; with GCC's ASan, UBSan and TSan runtimes (tools/test.sh --sanitize, --tsan)
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers vulkan-tools
  glslang-tools spirv-tools
  libglm-dev libtinygltf-dev libassimp-dev libmeshoptimizer-dev libnanoflann-dev libeigen3-dev
  nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev libstb-dev libpng-dev
  zlib1g-dev libtomlplusplus-dev libgtest-dev libbenchmark-dev libtorch-dev libopenblas0-openmp
  libgloo-dev   # Gloo's headers, which LibTorch's distributed engine (c10d) includes (train/distributed.h)
  libplplot-dev plplot-driver-cairo fonts-dejavu-core
  clang llvm libclang-rt-14-dev   # tools/fuzz.sh: libFuzzer and the sanitizers' runtimes, llvm-symbolizer
  python3-dev pybind11-dev python3-numpy python3-pytest python3-torch  # the Python module (docs/python.md)
  python3-pil  # tools/make_large_inputs.py upscale (docs/reliability.md)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "setup: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
