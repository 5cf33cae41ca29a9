"""`make bench`: every benchmark, one after the other, printing its figures.

The load sweep and the soak take a while: WRISTPILOT_BENCH_LOAD_SIZES (default
10,25,50,75,100; empty skips it) and WRISTPILOT_BENCH_SOAK_MINUTES (default 2; 0 skips
it; the full soak is `make bench WRISTPILOT_BENCH_SOAK_MINUTES=30`, or
`python bench/bench_soak.py --minutes 30`) choose how much of them runs. The recognition
benchmarks read the UCR recordings from `--data-dir DIR`, else WRISTPILOT_BENCH_DATA,
else the repository's copy (data_dir.py): `make bench WRISTPILOT_BENCH_DATA=DIR`.
"""

import argparse
import os

import bench_gestures
import bench_latency
import bench_load
import bench_pipeline
import bench_safety
import bench_soak
import bench_spotting
import data_dir

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    data_dir.add_argument(parser)
    # Checked before the long benchmarks, so a wrong folder fails at once.
    data = data_dir.resolve(parser.parse_args().data_dir)
    bench_pipeline.main()
    print()
    bench_latency.main()
    print()
    bench_safety.main()
    print()
    bench_gestures.main(data)
    print()
    bench_spotting.main(data)
    sizes = os.environ.get("WRISTPILOT_BENCH_LOAD_SIZES", "10,25,50,75,100").strip()
    if sizes:
        print()
        bench_load.main(tuple(int(n) for n in sizes.split(",")))
    minutes = float(os.environ.get("WRISTPILOT_BENCH_SOAK_MINUTES", "2"))
    if minutes > 0:
        print()
        bench_soak.main(minutes)
