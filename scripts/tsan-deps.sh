#!/usr/bin/env bash
# Builds the two libraries whose parallel code vdbrecon runs, oneTBB and OpenVDB, with
# ThreadSanitizer, for scripts/sanitize.sh --thread.
# Usage: scripts/tsan-deps.sh PREFIX
# Puts PREFIX/lib/libtbb.so.12 and PREFIX/lib/libopenvdb.so.10.0; a library already there is
# not built again.
#
# Why: Debian's libtbb.so and libopenvdb.so are not instrumented. ThreadSanitizer then cannot
# see how TBB hands tasks between threads, nor what OpenVDB's precompiled tools (its explicit
# template instantiations: volumeToMesh, sdfToFogVolume, LevelSetFilter, particlesToSdf, the
# trees' accessor registries) do in their threads, and reports the memory they hand over as
# races (docs/robustness.md). The sources are the upstream tarballs of the installed
# packages' own versions (libtbb-dev, libopenvdb-dev), fetched from the Debian mirror
# ($VDBRECON_DEBIAN_MIRROR, default http://deb.debian.org/debian) and checked against the
# SHA-256 sums of the suite's source index; OpenVDB is configured as Debian's is, and its
# generated version.h must equal the installed one (the same ABI). The OpenVDB build is long
# (docs/benchmarks.md has its time).
set -euo pipefail
prefix=$1
mirror=${VDBRECON_DEBIAN_MIRROR:-http://deb.debian.org/debian}
codename=$(. /etc/os-release && echo "$VERSION_CODENAME")
for tool in curl xz cmake ninja python3; do
    command -v "$tool" >/dev/null || {
        echo "tsan-deps: $tool is missing (scripts/install-deps.sh installs it)" >&2
        exit 1
    }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$prefix/lib"

# The source package of the installed binary package $1, unpacked into $work/$1: its upstream
# tarball, as the suite's source index names it, checked against the index's SHA-256.
fetch_source() {
    local binary=$1 package version upstream
    package=$(dpkg-query -W -f='${source:Package}' "$binary")
    version=$(dpkg-query -W -f='${source:Version}' "$binary")
    upstream=${version%-*}
    upstream=${upstream#*:}
    local suite entry=""
    for suite in "$codename" "$codename-updates"; do
        [ -f "$work/Sources.$suite" ] ||
            curl -fsSL "$mirror/dists/$suite/main/source/Sources.xz" | xz -d > "$work/Sources.$suite" ||
            continue
        entry=$(python3 -c '
import sys
package, version = sys.argv[1], sys.argv[2]
for para in open(sys.argv[3]).read().split("\n\n"):
    fields, key = {}, None
    for line in para.splitlines():
        if line.startswith(" ") and key:
            fields[key].append(line.strip())
        elif ":" in line:
            key, _, value = line.partition(":")
            fields[key] = [value.strip()] if value.strip() else []
    if fields.get("Package") == [package] and fields.get("Version") == [version]:
        for entry in fields["Checksums-Sha256"]:
            sha, size, name = entry.split()
            if ".orig.tar." in name:
                print(fields["Directory"][0], sha, name)
        break
' "$package" "$version" "$work/Sources.$suite")
        [ -n "$entry" ] && break
    done
    if [ -z "$entry" ]; then
        echo "tsan-deps: $package $version is not in $mirror's $codename source indexes" >&2
        exit 1
    fi
    local directory sha name
    read -r directory sha name <<< "$entry"
    curl -fsSL "$mirror/$directory/$name" -o "$work/$name"
    echo "$sha  $work/$name" | sha256sum --quiet -c -
    mkdir -p "$work/$binary"
    tar -xf "$work/$name" -C "$work/$binary" --strip-components=1
    echo "tsan-deps: building $package $upstream with ThreadSanitizer" >&2
}

flags="-O1 -g1 -fsanitize=thread -fno-omit-frame-pointer"

if [ ! -f "$prefix/lib/libtbb.so.12" ]; then
    fetch_source libtbb-dev
    cmake -S "$work/libtbb-dev" -B "$work/tbb" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DTBB_SANITIZE=thread -DTBB_TEST=OFF -DTBB_EXAMPLES=OFF -DTBB_STRICT=OFF \
        > "$work/tbb.log"
    cmake --build "$work/tbb" --target tbb >> "$work/tbb.log" || {
        tail -n 30 "$work/tbb.log" >&2
        exit 1
    }
    find "$work/tbb" -name 'libtbb.so*' -exec cp -P {} "$prefix/lib/" \;
fi

if [ ! -f "$prefix/lib/libopenvdb.so.10.0" ]; then
    fetch_source libopenvdb-dev
    # Debian's configuration, as its installed version.h records it (Blosc, delayed loading,
    # Imath's half, explicit instantiation), with only the core library built.
    cmake -S "$work/libopenvdb-dev" -B "$work/openvdb" -G Ninja -DCMAKE_BUILD_TYPE=None \
        -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=thread" \
        -DOPENVDB_CORE_SHARED=ON -DOPENVDB_CORE_STATIC=OFF -DOPENVDB_BUILD_BINARIES=OFF \
        -DOPENVDB_BUILD_PYTHON_MODULE=OFF -DOPENVDB_BUILD_UNITTESTS=OFF -DOPENVDB_BUILD_DOCS=OFF \
        -DOPENVDB_BUILD_AX=OFF -DUSE_NANOVDB=OFF -DUSE_BLOSC=ON -DUSE_ZLIB=ON \
        -DUSE_IMATH_HALF=ON -DUSE_EXPLICIT_INSTANTIATION=ON > "$work/openvdb.log"
    generated=$(find "$work/openvdb" -path '*openvdb/version.h' | head -n 1)
    if ! cmp -s "$generated" /usr/include/openvdb/version.h; then
        echo "tsan-deps: OpenVDB configured unlike the installed headers:" >&2
        diff "$generated" /usr/include/openvdb/version.h >&2 || true
        exit 1
    fi
    cmake --build "$work/openvdb" --target openvdb_shared >> "$work/openvdb.log" || {
        tail -n 30 "$work/openvdb.log" >&2
        exit 1
    }
    find "$work/openvdb" -name 'libopenvdb.so*' -exec cp -P {} "$prefix/lib/" \;
fi
echo "tsan-deps: instrumented libtbb and libopenvdb in $prefix/lib" >&2
