"""`make bench`: every benchmark, one after the other, printing its figures."""

import bench_gestures
import bench_latency
import bench_pipeline

if __name__ == "__main__":
    bench_pipeline.main()
    print()
    bench_latency.main()
    print()
    bench_gestures.main()
