"""A 256-member sweep of the arm scenario batched (``mujoco.batch``, vectorised sensor,
observer and controller) against the same 256 members run one by one, in one process, at
one physics step per control period. Prints the speed-up and members × simulated seconds
per wall second; ends with one JSON line. Run: ``python benchmarks/bench_sweep.py``.

Aim (issue 7): ≥ 5× on this 2-core machine. The members: IOLTDC with the input-aware TDO
from rest (the loop runs its whole second), 4 model scales × 4 α × 4 noise levels × 4
seeds.
"""

import json
import tempfile
import time
from pathlib import Path

import yaml

from tdo_mj.apps.sweep import execute, spec
from tdo_mj.apps.sweep.batch import BatchLoop
from tdo_mj.core import runner

ROOT = Path(__file__).resolve().parent.parent
DURATION = 1.0

SWEEP = {
    "name": "bench",
    "base": str(ROOT / "scenarios" / "flexarm-ioltdc-paper.yaml"),
    "overrides": {"duration": DURATION, "initial_state": "rest",
                  "plant.physics_dt": 0.001, "plant.integrator": "implicitfast"},
    "variants": ["tdo-ia"],
    "axes": [{"path": "controller.model_scale", "values": [0.8, 0.9, 1.0, 1.1]},
             {"path": "observer.alpha", "values": [0.7, 0.8, 0.85, 0.9]},
             {"path": "sensor.noise_std", "values": [0.0, 1e-6, 1e-5, 1e-4]},
             {"path": "sensor.seed", "values": [0, 1, 2, 3]}],
}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "bench.yaml"
        f.write_text(yaml.safe_dump(SWEEP))
        sw = spec.load(f)
    lanes = [(m.sc, m.sc.variants[0]) for m in sw.members]
    assert len(lanes) == 256
    t0 = time.perf_counter()
    for shard in execute.shards(sw, size=256):
        batched = BatchLoop([lanes[ln.member] for ln in shard]).run()
    t_batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    single = [runner.run_variant(sc, v) for sc, v in lanes]
    t_single = time.perf_counter() - t0
    sim = sum(tr.n_written for tr in single) * lanes[0][0].L
    div = sum(tr.diverged for tr in single)
    assert div == sum(tr.diverged for tr in batched)
    print(f"256 members × {DURATION:g} s (1 physics step per period, implicitfast), "
          f"{div} diverged")
    print(f"  one by one {t_single:.2f} s, batched {t_batch:.2f} s → speed-up "
          f"{t_single / t_batch:.1f}× (aim ≥ 5)")
    print(f"  batched: {sim / t_batch:.0f} member·sim-s per wall s "
          f"(one by one: {sim / t_single:.0f})")
    print(json.dumps({"speedup": round(t_single / t_batch, 2),
                      "member_sim_s_per_wall_s": round(sim / t_batch, 1)}))


if __name__ == "__main__":
    main()
