#!/usr/bin/env bash
# Build the Reference FMUs' fmusim (tag v0.0.39, which reads FMI 2.0 and 3.0) from source trees the
# caller has (this machine has no internet access for its own download scripts):
#
#   tools/build_fmusim.sh REFERENCE_FMUS_0.0.39 ZLIB_1.3.1 LIBXML2_2.14.1 SUNDIALS_7.3.0 OUT
#
# Each argument is an unpacked source tree at that tag; OUT receives the build and prints the path
# of the fmusim executable. zlib, libxml2 and CVODE are built static, with the options of the
# Reference FMUs' build/build_*.py scripts, into the places fmusim/CMakeLists.txt looks for them.
set -euo pipefail
if [ $# -ne 5 ]; then
    sed -n 2,9p "$0" >&2
    exit 2
fi
ref=$1 zlib=$2 libxml2=$3 sundials=$4 out=$5
platform=x86_64-linux
mkdir -p "$out"
cp -a "$ref" "$out/rf"
b=$out/rf/build
cp -a "$zlib" "$b/zlib-1.3.1"
cmake -S "$zlib" -B "$b/zlib-$platform/build" -DCMAKE_INSTALL_PREFIX="$b/zlib-$platform/install" >/dev/null
cmake --build "$b/zlib-$platform/build" --target install -j2 >/dev/null
cmake -S "$libxml2" -B "$b/libxml2-$platform/build" -DCMAKE_INSTALL_PREFIX="$b/libxml2-$platform/install" \
    -DBUILD_SHARED_LIBS=OFF -DLIBXML2_WITH_ICONV=OFF -DLIBXML2_WITH_LZMA=OFF -DLIBXML2_WITH_PYTHON=OFF \
    -DLIBXML2_WITH_THREADS=OFF -DLIBXML2_WITH_ZLIB=OFF -DLIBXML2_WITH_TESTS=OFF -DLIBXML2_WITH_PROGRAMS=OFF >/dev/null
cmake --build "$b/libxml2-$platform/build" --target install -j2 >/dev/null
cmake -S "$sundials" -B "$b/cvode-$platform/build" -DCMAKE_INSTALL_PREFIX="$b/cvode-$platform/install" \
    -DBUILD_SHARED_LIBS=OFF -DBUILD_TESTING=OFF -DEXAMPLES_INSTALL=OFF -DEXAMPLES_ENABLE_C=OFF \
    -DSUNDIALS_ENABLE_ERROR_CHECKS=OFF -DBUILD_ARKODE=OFF -DBUILD_CVODES=OFF -DBUILD_IDA=OFF -DBUILD_IDAS=OFF \
    -DBUILD_KINSOL=OFF -DBUILD_CVODE=ON >/dev/null
cmake --build "$b/cvode-$platform/build" --target install -j2 >/dev/null
cmake -S "$out/rf" -B "$out/rf/out" -DWITH_FMUSIM=ON -DFMI_VERSION=3 -DFMI_ARCHITECTURE=x86_64 >/dev/null
cmake --build "$out/rf/out" --target fmusim -j2 >/dev/null
echo "$out/rf/out/fmusim/fmusim"
