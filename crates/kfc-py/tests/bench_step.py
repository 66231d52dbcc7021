"""Per-call cost of `Controller.step` from Python (not a test: run it and read the number).

    python crates/kfc-py/tests/bench_step.py
"""

import time

import kfc


def main(n=200_000, repeats=5):
    ref = kfc.Trajectory.infeasible(kfc.Track.resolve("figure8"), 3.0)
    ctrl = kfc.Kfc()
    s = ref.sample(0.0)
    x, y, th, v = s["x_m"], s["y_m"] + 0.05, s["heading_rad"], s["speed_mps"]
    ctrl.reset(0.0, x, y, th, v)
    step = ctrl.step
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            step(k * 0.01, x, y, th, v, ref)
        best = min(best, (time.perf_counter() - t0) / n)
    t0 = time.perf_counter()
    for k in range(n):
        k * 0.01
    loop = (time.perf_counter() - t0) / n
    print(f"kfc.Kfc.step from Python: {best * 1e6:.3f} us per call (best of {repeats} x {n}; "
          f"the bare Python loop is {loop * 1e6:.3f} us)")


if __name__ == "__main__":
    main()
