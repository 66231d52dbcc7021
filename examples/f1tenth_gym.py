"""One lap of the public F1tenth gym (f1tenth_gym's classic ``f110_gym:f110-v0`` API) driven by
kfc's ``kfc-path`` controller, the car and the track in the gym's own conventions.

The gym is not on PyPI; get it from its repository (Python 3.8-3.10, gym 0.19)::

    git clone https://github.com/f1tenth/f1tenth_gym && pip install -e f1tenth_gym
    git clone https://github.com/f1tenth/f1tenth_racetracks       # maps + centre lines
    pip install .          # this repository's kfc module, from its root
    python examples/f1tenth_gym.py f1tenth_racetracks Oschersleben

What kfc does for the gym: ``kfc.vehicle_from_f1tenth`` reads the gym's parameter dict (so the
controller, its speed cap and the reference's calibrated limit are the gym's car),
``ctrl.action(t, obs)`` takes the gym's observation dict (the centre of gravity's pose and speed,
turned into the rear axle's by ``kfc.rear_axle_state``) and returns the gym's action
``[[steer, speed]]``. ``setup`` is the whole glue; the tests run it on observation dicts of the
gym's format.
"""

import sys

import numpy as np

import kfc


def setup(params, centerline, v_max_mps=8.0, controller="kfc-path"):
    """The controller following the feasible reference of ``centerline`` (a CSV file or a
    built-in name) for the gym car ``params``, and the gym's start pose (its CG) on it."""
    vehicle = kfc.vehicle_from_f1tenth(params)
    ref = kfc.reference(kfc.Track.resolve(centerline), "feasible", v_max_mps, config={"vehicle": vehicle})
    ctrl = kfc.controller(controller, {"vehicle": vehicle})
    ctrl.reference = ref
    s, lr = ref.sample(0.0), vehicle["lr_m"]
    th = s["heading_rad"]
    return ctrl, np.array([[s["x_m"] + lr * np.cos(th), s["y_m"] + lr * np.sin(th), th]])


if __name__ == "__main__":
    import gym  # f1tenth_gym, see above

    root, name = sys.argv[1], sys.argv[2]
    env = gym.make("f110_gym:f110-v0", map=f"{root}/{name}/{name}_map", map_ext=".png", num_agents=1).unwrapped
    ctrl, start = setup(env.params, f"{root}/{name}/{name}_centerline.csv")
    obs, _, done, _ = env.reset(start)
    t = 0.0
    while not done and obs["lap_counts"][0] < 1:  # the lap loop
        obs, _, done, _ = env.step(ctrl.action(t, obs))
        t += env.timestep
    print(f"{name}: lap in {t:.2f} s, collision: {bool(obs['collisions'][0])}")
