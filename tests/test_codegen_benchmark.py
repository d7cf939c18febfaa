"""benchmarks.codegen runs (tiny shape) and says what Taichi's optimised IR holds."""

import json
import subprocess
import sys


def test_the_codegen_benchmark_times_every_build_and_reads_taichis_ir():
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.codegen", "--shape", "34", "96", "--lanes", "8", "--steps", "2"]
        + ["--repeats", "1", "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    result = json.loads(out[out.index("{") :])
    builds = {b["build"]: b for b in result["builds"]}
    assert {"Taichi, 1 node per iteration", "Taichi, 8 nodes per iteration"} <= set(builds)
    assert all(b["mlups_median"] > 0 for b in builds.values())
    ir = result["taichi_llvm_ir"]
    assert ir and all(info["fmul_instructions"] > 0 for info in ir.values())
