#!/usr/bin/env bash
# Benchmarks (not tests). Usage:
#   scripts/bench.sh read [POINTS] | mc [REPEATS] | splat [--repeat N] [POINTS...] | e2e [POINTS] | city [POINTS...]
#                    | quality [REPEATS] | heap [POINTS] | laz [REPEATS] | simplify [POINTS]
#   laz:  LAZ decoding against the independent laz-perf decoder (npm), record for record and
#         in points per second on 1 and 2 threads: scripts/check-laz.sh (its header says more).
#   quality: accuracy against Open3D's Screened Poisson (depths 9 and 10; Debian
#         python3-open3d, installed here when missing) on the same points with the same
#         normals: a sphere of radius 10 voxels and a torus whose tube is 4 voxels (generated,
#         with exact normals and fine reference tessellations; vdbrecon given --voxel 0.1,
#         the samples' spacing, which its estimate cannot see in so sparse a cloud), and the Happy Buddha's 200 k
#         samples against its mesh when ../shared/data holds them. Time (median of REPEATS
#         alternated runs, default 3) and peak RSS of each whole process; Chamfer, Hausdorff
#         and F-scores at 0.01 / 0.05 / 0.1 % of the reference's diagonal; boundary edges and
#         components (scripts/quality.py; shared/docs/evaluation.md states the method). The
#         Buddha also with 1 % outliers (uniform in its box, random normals). Then the open
#         scans of ../shared/data (Autzen, Lone Star, office1): boundary edges, components,
#         area.
#   city: `vdbrecon reconstruct --memory-limit 4G` on streamed synthetic cities (`vdbrecon demo
#         --city N`, default 10 M and 100 M points; normals in the file): wall time, peak RSS
#         (which must stay under the limit), points/s, the tiles chosen, and the time ratio of
#         each size to the first (10x the points should cost at most 11x the time).
#   e2e:  `vdbrecon reconstruct` against `vdb_tool -read -points2ls -ls2mesh -write` (OpenVDB's
#         command-line tool, sphere union r=2 w=3) on the generated city block of POINTS
#         points (default 10,000,000) with normals in the file, same voxel size (vdbrecon's
#         default, from the point spacing): wall time and peak RSS, medians of three runs
#         each, alternated; vdb_tool also with vdbrecon's heap (mimalloc on large OS pages,
#         preloaded), so that the ratio on equal allocators is measured too.
#         Then vdbrecon on the same points without normals: normal estimation speed,
#         propagation time and peak RSS per point.
#   splat: points per second of vdbrecon's oriented splat and OpenVDB's particlesToSdf on the
#         same generated city points (default 1 M and 10 M), same voxel size and band, in one
#         process; three runs each way, alternated, then the medians (`--repeat N` first to
#         change the count).
#   mc:   marching cubes, vdbrecon's extractor against OpenVDB's volumeToMesh in the same
#         process on the same grids (sphere r=400 voxels; a ~50 M voxel city scene), at 1 and
#         2 threads; medians of REPEATS runs (default 3).
#   heap: the allocator candidates on `reconstruct` of the generated city (default 10 M points),
#         with normals in the file and without: mimalloc on large pages (the executable's heap),
#         the same with an arena (VDBRECON_HEAP_ARENA=1), mimalloc on 4 KiB pages
#         (VDBRECON_HUGE_PAGES=0) and jemalloc with transparent
#         huge pages (preloaded, so it takes every call). Three alternated runs each; wall time,
#         peak RSS, and the medians of the read, splat and marching-cubes stages. glibc's heap
#         and TBB's scalable allocator (whose preloaded proxy crashes beside a linked mimalloc)
#         need a build with -DVDBRECON_MIMALLOC=OFF (docs/benchmarks.md, "The heap").
#   simplify: `--simplify` against OpenVDB's adaptive meshing (`vdb_tool -ls2mesh adapt=A`,
#         volumeToMesh) on the same grids: the generated city of POINTS points (default 10 M,
#         normals in the file, 10 cm voxels) and Lone Star from ../shared/data when present
#         (default voxel). Each grid is written once by `reconstruct --vdb`, then meshed by
#         `vdbrecon mesh`. vdbrecon at errors of 0.25, 0.5 and 1 voxel: triangles, the simplify
#         stage's time, and the distances (`check --ref`: Chamfer as the mean, Hausdorff as the
#         max) to its unsimplified mesh; vdb_tool at adaptivity 0.1, 0.3 and 0.5: triangles,
#         time and the distances to its own mesh at adaptivity 0; then vdbrecon at each of
#         those triangle counts (--target-ratio, the error left free).
#   read: reading speed of a generated binary PLY (double xyz, normals, labels) and a LAS 1.2
#         file of POINTS points (default 10,000,000), through `vdbrecon info`, which streams
#         every point and computes the bounds. Three runs each; the median is reported.
# Output files go to $VDBRECON_BENCH_DIR (default /tmp/vdbrecon-bench); they are large.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_BUILD_DIR:-$root/build}
work=${VDBRECON_BENCH_DIR:-/tmp/vdbrecon-bench}
what=${1:-read}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" vdbrecon vdbrecon_make_bench_data vdbrecon_mc_bench vdbrecon_splat_bench
mkdir -p "$work"
exe="$build/cli/vdbrecon"

median_read() {  # prints "seconds MB/s Mpoints/s" of the median of three `info` runs
    local file=$1
    for _ in 1 2 3; do
        "$exe" info "$file" | awk '/^read in:/ {gsub(/[(),]/, ""); print $3, $5, $7}'
    done | sort -n | sed -n 2p
}

case "$what" in
    laz)
        exec "$root/scripts/check-laz.sh" "${2:-3}"
        ;;
    read)
        points=${2:-10000000}
        ply="$work/demo/demo_points.ply"
        las="$work/points.las"
        [ -f "$ply" ] && [ "$("$exe" info --json "$ply" | awk -F': ' '/"points"/ {print $2+0}')" = "$points" ] ||
            "$exe" demo --points "$points" -o "$work/demo" > /dev/null
        [ -f "$las" ] || "$build/tests/vdbrecon_make_bench_data" las "$points" "$las"
        printf '%-32s %12s %10s %10s %12s\n' file bytes seconds MB/s Mpoints/s
        for f in "$ply" "$las"; do
            read -r s mbs mps < <(median_read "$f")
            printf '%-32s %12s %10s %10s %12s\n' "$(basename "$f")" "$(stat -c %s "$f")" "$s" "$mbs" "$mps"
        done
        ;;
    mc)
        "$build/tests/vdbrecon_mc_bench" "$work" "${2:-3}"
        ;;
    quality)
        if ! /usr/bin/python3 -c 'import open3d' 2>/dev/null; then
            $([ "$(id -u)" -eq 0 ] || echo sudo) apt-get install -y -q --no-install-recommends python3-open3d
        fi
        q="$work/quality"
        mkdir -p "$q"
        # Spacing 0.1, the voxel given: radius 1 is 10 voxels, the torus's tube 0.4 is 4.
        "$build/tests/vdbrecon_make_bench_data" sphere 1257 "$q/sphere.ply" "$q/sphere_ref.ply"
        "$build/tests/vdbrecon_make_bench_data" torus 1895 "$q/torus.ply" "$q/torus_ref.ply"
        inputs=("sphere=$q/sphere.ply:$q/sphere_ref.ply:0.1" "torus=$q/torus.ply:$q/torus_ref.ply:0.1")
        data="$root/../shared/data"
        if [ -f "$data/ply/happy_buddha_sample200k.ply" ]; then
            buddha="$data/ply/happy_buddha_sample200k.ply"
            ref="$data/raw/stanford/happy_vrip_res3.ply"
            "$build/tests/vdbrecon_make_bench_data" outliers 1 "$buddha" "$q/buddha_outliers.ply"
            inputs+=("buddha=$buddha:$ref" "buddha+1%=$q/buddha_outliers.ply:$ref")
        fi
        python3 "$root/scripts/quality.py" "$exe" "$root/scripts/poisson.py" "$q" "${2:-3}" "${inputs[@]}"
        # Open scans (shared/docs/evaluation.md): one sheet, so boundary edges, components and
        # area, at vdbrecon's defaults.
        echo
        printf '| open scan | points | time (s) | boundary edges | components | area |\n|---|---|---|---|---|---|\n'
        for scan in autzen_trim lone_star office1_kinect; do
            f="$data/ply/$scan.ply"
            [ -f "$f" ] || continue
            points=$("$exe" info --json "$f" | python3 -c 'import json, sys; print(json.load(sys.stdin)["points"])')
            start=$(date +%s.%N)
            "$exe" reconstruct "$f" -o "$q/$scan.ply" --no-preview > /dev/null
            end=$(date +%s.%N)
            "$exe" check "$q/$scan.ply" --json > "$q/$scan.json" || true  # exit 6: open
            python3 -c '
import json, sys
c = json.load(open(sys.argv[1]))
print("| %s | %s | %.2f | %d | %d | %.1f |" % (sys.argv[2], sys.argv[3],
      float(sys.argv[5]) - float(sys.argv[4]), c["boundary_edges"], c["components"], c["area"]))' \
                "$q/$scan.json" "$scan" "$points" "$start" "$end"
        done
        ;;
    splat)
        shift
        "$build/tests/vdbrecon_splat_bench" "$@"
        ;;
    e2e)
        points=${2:-10000000}
        with="$work/city_$points.ply"
        without="$work/city_xyz_$points.ply"
        [ -f "$with" ] || "$build/tests/vdbrecon_make_bench_data" city "$points" "$with"
        [ -f "$without" ] || "$build/tests/vdbrecon_make_bench_data" city-xyz "$points" "$without"
        "$exe" reconstruct "$with" -o "$work/e2e_vdbrecon.ply" --report "$work/e2e_report.json" > /dev/null
        voxel=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['values']['voxel_size'])" "$work/e2e_report.json")
        echo "points $points, voxel $voxel"
        timed() {  # prints "seconds peak_KB" of one run of the command
            /usr/bin/time -f '%e %M' -o "$work/time.txt" "$@" > /dev/null 2>&1
            cat "$work/time.txt"
        }
        # vdbrecon links mimalloc on large OS pages (README, Precision and memory): vdb_tool
        # runs as shipped, and once more preloaded with the same heap and setting.
        mimalloc=$(ls /usr/lib/*/libmimalloc.so.2 | head -1)
        for _ in 1 2 3; do
            echo "vdbrecon $(timed "$exe" reconstruct "$with" -o "$work/e2e_vdbrecon.ply" --voxel "$voxel" --no-preview)"
            echo "vdb_tool $(timed vdb_tool -read "$with" -points2ls voxel="$voxel" radius=2 width=3 -ls2mesh \
                -write "$work/e2e_vdb_tool.ply")"
            echo "vdb_tool_mimalloc $(LD_PRELOAD=$mimalloc MIMALLOC_LARGE_OS_PAGES=1 timed vdb_tool \
                -read "$with" -points2ls voxel="$voxel" radius=2 width=3 -ls2mesh -write "$work/e2e_vdb_tool.ply")"
        done > "$work/e2e_runs.txt"
        python3 - "$work/e2e_runs.txt" <<'PY'
import statistics, sys
runs = {}
for line in open(sys.argv[1]):
    tool, sec, kb = line.split()
    runs.setdefault(tool, []).append((float(sec), int(kb)))
med = {t: (statistics.median(s for s, _ in r), statistics.median(k for _, k in r) / 1024) for t, r in runs.items()}
for t, (s, mb) in med.items():
    print(f"{t:14s} {s:8.2f} s {mb:8.0f} MB   (runs: {', '.join(f'{x:.2f}' for x, _ in runs[t])})")
a = med["vdbrecon"]
for peer, what in (("vdb_tool", "vdb_tool as shipped"), ("vdb_tool_mimalloc", "vdb_tool on the same heap")):
    b = med[peer]
    print(f"vdbrecon is {b[0] / a[0]:.2f}x faster than {what} at {a[1] / b[1]:.2f}x the memory")
PY
        "$exe" reconstruct "$without" -o "$work/e2e_estimated.ply" --voxel "$voxel" --report "$work/e2e_estimated.json" > /dev/null
        python3 - "$work/e2e_estimated.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
n = r["counts"]["points"]
for s in r["stages"]:
    print(f"  {s['name']:10s} {s['seconds']:8.2f} s  peak RSS so far {s['peak_rss_bytes'] / n:6.0f} B/point")
print(f"normal estimation: {r['values']['normals_points_per_second'] / 1e6:.2f} M points/s")
PY
        ;;
    heap)
        points=${2:-10000000}
        lib=/usr/lib/$(gcc -print-multiarch)
        for p in libjemalloc-dev; do
            dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
                $([ "$(id -u)" -eq 0 ] || echo sudo) apt-get install -y -q --no-install-recommends "$p"
        done
        with="$work/city_$points.ply"
        without="$work/city_xyz_$points.ply"
        [ -f "$with" ] || "$build/tests/vdbrecon_make_bench_data" city "$points" "$with"
        [ -f "$without" ] || "$build/tests/vdbrecon_make_bench_data" city-xyz "$points" "$without"
        names=(mimalloc-large mimalloc-large-arena mimalloc jemalloc-thp)
        envs=("" "VDBRECON_HEAP_ARENA=1" "VDBRECON_HUGE_PAGES=0"
              "LD_PRELOAD=$lib/libjemalloc.so.2 MALLOC_CONF=thp:always,metadata_thp:auto")
        run=0
        for _ in 1 2 3; do
            for input in "$with" "$without"; do
                for i in "${!names[@]}"; do
                    # shellcheck disable=SC2086
                    env ${envs[$i]} /usr/bin/time -f '%e %M' -o "$work/time.txt" "$exe" reconstruct "$input" \
                        -o "$work/heap.ply" --no-preview --report "$work/heap.json" > /dev/null 2>&1
                    echo "$(basename "$input" .ply) ${names[$i]} $(cat "$work/time.txt") $work/heap.json"
                    cp "$work/heap.json" "$work/heap_$(basename "$input" .ply)_${names[$i]}_$((run += 1)).json"
                done
            done
        done > "$work/heap_runs.txt"
        python3 - "$work" <<'PY'
import glob, json, os, statistics, sys
work = sys.argv[1]
rows = {}
for line in open(os.path.join(work, "heap_runs.txt")):
    inp, name, sec, kb, _ = line.split()
    rows.setdefault((inp, name), []).append((float(sec), int(kb)))
stages = {}
for f in glob.glob(os.path.join(work, "heap_*_*.json")):
    base = os.path.basename(f)[5:]
    r = json.load(open(f))
    for key in rows:
        if base.startswith(f"{key[0]}_{key[1]}_"):
            for s in r["stages"]:
                stages.setdefault(key, {}).setdefault(s["name"], []).append(s["seconds"])
    os.remove(f)
print("| input | heap | time | peak RSS | read | splat | extract |")
print("|---|---|---|---|---|---|---|")
for (inp, name), runs in rows.items():
    st = stages.get((inp, name), {})
    med = lambda k: statistics.median(st[k]) if k in st else float("nan")
    print(f"| {inp} | {name} | {statistics.median(s for s, _ in runs):.2f} s | "
          f"{statistics.median(k for _, k in runs) / 1024:.0f} MB | {med('read'):.2f} s | "
          f"{med('splat'):.2f} s | {med('extract'):.2f} s |")
PY
        ;;
    city)
        shift
        [ $# -gt 0 ] || set -- 10000000 100000000
        limit=4G
        for points in "$@"; do
            input="$work/city_stream_$points.ply"
            [ -f "$input" ] || "$exe" demo --city "$points" --no-preview -o "$input" > /dev/null 2>&1
            /usr/bin/time -f '%e %M' -o "$work/time.txt" "$exe" reconstruct "$input" -o "$work/city_mesh_$points.ply" \
                --memory-limit "$limit" --report "$work/city_report_$points.json" > /dev/null 2>&1
            echo "$points $(cat "$work/time.txt") $work/city_report_$points.json"
            rm -f "$work/city_mesh_$points.ply"
        done > "$work/city_runs.txt"
        python3 - "$work/city_runs.txt" "$limit" <<'PY'
import json, sys
limit = float(sys.argv[2].rstrip("G")) * 2**30
first = None
for line in open(sys.argv[1]):
    points, sec, kb, report = line.split()
    points, sec, rss = int(points), float(sec), int(kb) * 1024
    r = json.load(open(report))
    tiles = r["counts"].get("tiles", 0)
    stages = ", ".join(f"{s['name']} {s['seconds']:.1f}" for s in r["stages"])
    first = first or (points, sec)
    ratio = (sec / first[1]) / (points / first[0])
    print(f"{points / 1e6:6.0f} M points: {sec:7.1f} s, peak RSS {rss / 2**30:5.2f} GiB "
          f"({'under' if rss < limit else 'OVER'} {sys.argv[2]}), {points / sec / 1e6:5.2f} M points/s, "
          f"{tiles or 'no'} tiles, {r['counts']['triangles'] / 1e6:.1f} M triangles; "
          f"time per point {ratio:.2f}x the first size's")
    print(f"    stages: {stages}")
PY
        ;;
    simplify)
        points=${2:-10000000}
        city="$work/city_$points.ply"
        [ -f "$city" ] || "$exe" demo --city "$points" --no-preview -o "$city" > /dev/null 2>&1
        inputs=("city:$city:--voxel 0.1")
        lone="$root/../shared/data/ply/lone_star.ply"
        [ -f "$lone" ] && inputs+=("lone_star:$lone:")
        distances() {  # mesh reference -> "chamfer hausdorff" (world units)
            # check exits 6 for an open mesh, which these are.
            { "$exe" check "$1" --ref "$2" --json 2> /dev/null || true; } | python3 -c \
                'import json,sys; d=json.load(sys.stdin); print("%.5f %.5f" % (d["chamfer"], d["hausdorff"]))'
        }
        triangles() {
            { "$exe" check "$1" --json 2> /dev/null || true; } | python3 -c 'import json,sys; print(json.load(sys.stdin)["triangles"])'
        }
        for entry in "${inputs[@]}"; do
            IFS=: read -r name input options <<< "$entry"
            grid="$work/simplify_$name.vdb"
            # shellcheck disable=SC2086  # options is a list of words
            "$exe" reconstruct "$input" $options --no-preview -o "$work/simplify_${name}_r.ply" --vdb "$grid" > /dev/null 2>&1
            full="$work/simplify_${name}_full.ply"
            "$exe" mesh "$grid" -o "$full" > /dev/null 2>&1
            total=$(triangles "$full")
            voxel=$("$exe" info "$grid" | awk '/voxel size:/ {print $3; exit}')
            echo "== $name: voxel $voxel, marching cubes $total triangles"
            for error in 0.25v 0.5v 1v; do
                out="$work/simplify_${name}_$error.ply"
                "$exe" mesh "$grid" -o "$out" --simplify "$error" --report "$work/simplify.json" > /dev/null 2>&1
                seconds=$(python3 -c 'import json,sys; print(next(round(s["seconds"],2) for s in json.load(open(sys.argv[1]))["stages"] if s["name"]=="simplify"))' "$work/simplify.json")
                n=$(triangles "$out")
                echo "vdbrecon --simplify $error: $n triangles ($(python3 -c "print(f'{$total/$n:.0f}')")x fewer), ${seconds} s; chamfer, hausdorff to its mesh: $(distances "$out" "$full")"
            done
            own="$work/simplify_${name}_a0.ply"
            vdb_tool -read "$grid" -ls2mesh adapt=0 -write "$own" > /dev/null 2>&1
            for adapt in 0.1 0.3 0.5; do
                out="$work/simplify_${name}_a$adapt.ply"
                start=$(date +%s.%N)
                vdb_tool -read "$grid" -ls2mesh adapt=$adapt -write "$out" > /dev/null 2>&1
                seconds=$(python3 -c "print(f'{$(date +%s.%N) - $start:.2f}')")
                n=$(triangles "$out")
                echo "vdb_tool adapt=$adapt: $n triangles, ${seconds} s (read, mesh, write); chamfer, hausdorff to its adapt=0 mesh: $(distances "$out" "$own")"
                ratio=$(python3 -c "print($n / $total)")
                ours="$work/simplify_${name}_t$adapt.ply"
                "$exe" mesh "$grid" -o "$ours" --simplify 1000v --target-ratio "$ratio" > /dev/null 2>&1
                echo "    vdbrecon at that count: $(triangles "$ours") triangles; chamfer, hausdorff to its mesh: $(distances "$ours" "$full")"
            done
        done
        ;;
    *)
        echo "usage: scripts/bench.sh read [POINTS] | mc [REPEATS] | splat [--repeat N] [POINTS...] | e2e [POINTS] | city [POINTS...] | simplify [POINTS]" >&2
        exit 1
        ;;
esac
