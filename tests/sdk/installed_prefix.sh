# What the SDK tests share, sourced after `set -uo pipefail` with the test's arguments
# <build dir> <repo root> <scratch dir>: a fresh scratch folder, the shell checks
# (tests/lib/checks.sh), `cmake --install` of the build into $scratch/prefix, and
#   build_example NAME   the example folder NAME (under examples/) configured and built against
#                        that prefix only, into $example (= $scratch/example)
build=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
lib=$(cd "$(dirname "${BASH_SOURCE[0]}")/../lib" && pwd)
source "$lib/checks.sh"
prefix=$scratch/prefix
example=$scratch/example

check "install" exit_code 0 "$scratch/install.txt" cmake --install "$build" --prefix "$prefix"

build_example() {
  check "configure the example against the prefix" exit_code 0 "$scratch/configure.txt" \
    cmake -S "$root/examples/$1" -B "$example" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release
  check "build the example" exit_code 0 "$scratch/build.txt" cmake --build "$example" -j 2
}
